"""Running scenarios: replays (`replay`, `rollout` for the native plugin's batched path),
ensembles over field errors (`ensemble`, `cluster` for Dask) and process signal handling
(`signals`), and the interface recorders implement (`recording`: `Recorder`, `RecordingInfo`,
`Frame`). Above `scenario/` and `native/`; the recorders (above this layer) implement that
interface, and nothing here imports a recorder."""
