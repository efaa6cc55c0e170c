"""Which plant a run integrates, and the layout of the plant's own states and parameters.

Every plant keeps the meaning of the state's first ten entries, ``[q (5), qd (5)]`` with
``q = [alpha, x, l, theta1, theta2]`` (``l`` the hoist drum's paid-out length, the angles
the payload's direction from the trolley), so the sensor, the controllers, the references
and the limit checks read ``X[:10]`` whatever the plant.  A plant with more degrees of
freedom puts its own states at the end of the integrated state::

    X = [q (5), qd (5), z (nz), p (np)]

(``z`` the controller's states).  The engine's record
:class:`~jibsway.engine.contract.CraneModel` says which plant runs (``plant_model``, one of
:data:`PLANT_IDS`), how many states it adds (``plant_np``, :func:`n_states`) and its
parameters (``rope_params``, laid out by :data:`ROPE_PARAMS`); the engine's workspace has
a scratch array of :func:`scratch_size` floats (``plant_scratch``) for a plant's own
matrices.  Addresses come from the :class:`~jibsway.model.layout.Layout` declarations
here (the class the controllers' layouts use), never from hand-numbered offsets.
"""

from __future__ import annotations

from .layout import Layout

PLANT_RIGID = 0
"""The rigid, massless rope of length ``l`` (the paper's model): no states of its own."""
PLANT_ELASTIC = 1
"""An elastic rope that only pulls (:mod:`jibsway.model.rope`): ``p = [r, r_dot]``."""
PLANT_HOOK = 2
"""A hook on the rigid rope and the payload on a sling below it (:mod:`jibsway.model.rigging`):
``p = [phi1, phi2, phi1_dot, phi2_dot]``, the sling's direction; ``X[:10]`` is the hook's."""

PLANT_IDS = {"rigid": PLANT_RIGID, "elastic": PLANT_ELASTIC}
"""The plant models a scenario names (``[rope] model``), by id."""

ELASTIC_STATES = Layout(
    "p",
    ("r", 1, "the payload's distance from the trolley [m]"),
    ("r_dot", 1, "its rate [m/s]"),
)
"""The elastic rope's states ``p``, from the start of ``p`` (``X[10 + nz:]``)."""
P_R = ELASTIC_STATES["r"]
P_RD = ELASTIC_STATES["r_dot"]
N_ELASTIC_STATES = ELASTIC_STATES.size  # a plain int: what compiled code reads

HOOK_STATES = Layout(
    "p",
    ("phi1", 1, "the sling's angle in the jib's vertical plane, as theta1 [rad]"),
    ("phi2", 1, "its angle out of that plane, as theta2 [rad]"),
    ("phi1_dot", 1, "the rate of phi1 [rad/s]"),
    ("phi2_dot", 1, "the rate of phi2 [rad/s]"),
)
"""The hook plant's states ``p``: the sling's absolute direction (the payload's from the hook)."""
P_PHI1 = HOOK_STATES["phi1"]
P_PHI2 = HOOK_STATES["phi2"]
P_PHI1D = HOOK_STATES["phi1_dot"]
P_PHI2D = HOOK_STATES["phi2_dot"]

ROPE_PARAMS = Layout(
    "rope_params",
    ("stiffness_EA", 1, "the rope's axial stiffness EA [N]: k = EA / l"),
    ("damping_ratio", 1, "damping ratio of the payload's axial mode: c = 2 zeta sqrt(k m)"),
    ("drum_mass", 1, "the hoist drum's inertia reflected to the rope [kg]"),
    ("r_min", 1, "the payload's least distance from the trolley [m]"),
    ("hook_mass", 1, "the hook's mass [kg] (the hook plant)"),
    ("sling_length", 1, "the sling's length from the hook to the payload [m] (the hook plant)"),
)
"""The elastic rope's parameters, ``CraneModel.rope_params`` (zeros for the rigid rope).
A plant that needs more adds its fields after these (same array, one shape for every run)."""
R_EA = ROPE_PARAMS["stiffness_EA"]
R_ZETA = ROPE_PARAMS["damping_ratio"]
R_DRUM = ROPE_PARAMS["drum_mass"]
R_RMIN = ROPE_PARAMS["r_min"]
R_HOOK = ROPE_PARAMS["hook_mass"]
R_SLING = ROPE_PARAMS["sling_length"]
N_ROPE_PARAMS = ROPE_PARAMS.size

ELASTIC_SCRATCH = Layout(
    "plant_scratch",
    ("x_payload", 10, "the payload's [q', qd'] with r for l"),
    ("u_payload", 3, "the input the payload's generalized force sees (none on l)"),
    ("tau_drive", 5, "the drive trains' losses and brakes"),
)
"""How the elastic rope uses ``Workspace.plant_scratch``."""
S_XP = ELASTIC_SCRATCH["x_payload"]
S_UP = ELASTIC_SCRATCH["u_payload"]
S_TD = ELASTIC_SCRATCH["tau_drive"]

HOOK_SCRATCH = Layout(
    "plant_scratch",
    ("p", 6, "the generated code's parameters [m, Mt, J0, g, m_hook, s]"),
    ("q", 7, "q = [alpha, x, l, theta1, theta2, phi1, phi2]"),
    ("qd", 7, "its rates"),
    ("tau", 7, "the generalized force"),
    ("rhs", 7, "C qd + G, then tau - C qd - G"),
    ("qdd", 7, "the accelerations"),
    ("M", (7, 7), "the mass matrix"),
    ("L", (7, 7), "its Cholesky factor"),
    ("J", (3, 7), "the payload's Jacobian"),
    ("Jh", (3, 5), "the hook's Jacobian on the first five coordinates"),
    ("fric", 3, "the friction (9) on alpha, x, l"),
)
"""How the hook plant (:func:`jibsway.model.rigging.rigging_rhs`) uses the plant scratch."""

N_HOOK_STATES = HOOK_STATES.size
N_ELASTIC_SCRATCH = ELASTIC_SCRATCH.size
N_HOOK_SCRATCH = HOOK_SCRATCH.size


# plain branches on plain ints, no tables: the FMU's generated source copies these
def n_states(plant_model: int) -> int:
    """``np``: the states the plant ``plant_model`` adds at the end of ``X``."""
    if plant_model == PLANT_ELASTIC:
        return N_ELASTIC_STATES
    if plant_model == PLANT_HOOK:
        return N_HOOK_STATES
    return 0


def scratch_size(plant_model: int) -> int:
    """The floats of ``Workspace.plant_scratch`` the plant ``plant_model`` uses."""
    if plant_model == PLANT_ELASTIC:
        return N_ELASTIC_SCRATCH
    if plant_model == PLANT_HOOK:
        return N_HOOK_SCRATCH
    return 0


def state_names(plant_model: int) -> tuple[str, ...]:
    """The trajectory columns of the plant's own states (empty for the rigid rope)."""
    if plant_model == PLANT_ELASTIC:
        return ("payload_r", "payload_r_dot")
    if plant_model == PLANT_HOOK:
        return tuple(HOOK_STATES.offsets)
    return ()
