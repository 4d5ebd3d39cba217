"""Monte-Carlo campaigns: many bench runs over drawn plants, on Dask's distributed scheduler."""
