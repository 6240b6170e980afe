"""Geometry every layer uses: rotations and quaternions (`rotations`), desired paths P(sigma)
(`path`) and small array helpers (`vectors`). Bottom layer: imports nothing of the package but
`errors` and `tomlio`."""
