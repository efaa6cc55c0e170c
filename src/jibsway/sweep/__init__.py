"""Monte Carlo campaigns: ``jibsway sweep`` over a campaign spec (:mod:`jibsway.campaign`)."""
