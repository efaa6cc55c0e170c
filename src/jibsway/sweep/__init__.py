"""Monte Carlo campaigns: sweep specs, the batched engine, local and Dask execution, reports."""
