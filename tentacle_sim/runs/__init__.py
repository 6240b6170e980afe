"""Running scenarios: replays (`replay`, `rollout` for the native plugin's batched path),
ensembles over field errors (`ensemble`, `cluster` for Dask) and process signal handling
(`signals`). Above `scenario/` and `native/`; recorders plug in through
`tentacle_sim.recorders.base.Recorder` and never import from here the other way."""
