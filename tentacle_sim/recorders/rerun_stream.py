"""Open a Rerun file stream with a default blueprint, and let its threads end after use.

Written against rerun-sdk 0.46. Each ``RecordingStream`` runs a batcher and a sink thread, and the
SDK keeps every stream created from Python in a list of all recordings until
``flush_and_cleanup_orphaned_recordings`` sweeps the ones nobody refers to (rerun issue #2116):
``disconnect()`` alone leaves both threads running. A default blueprint travels through a second
stream whose memory sink refers back to that stream (``MemorySinkStorage.rec``), so it is never
orphaned unless it is disconnected, and ``RecordingStream.save(default_blueprint=...)`` does not
hand it out. Without both steps a process leaks 4 threads per recording.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["open_file_stream", "end_released_streams"]


def open_file_stream(path: str | Path, *, application_id: str, recording_id: str | None, blueprint):
    """A new ``RecordingStream`` saving to `path`, with `blueprint` as the file's default blueprint.

    Equivalent to ``RecordingStream(...).save(path, default_blueprint=blueprint)``, except that
    the blueprint's own stream is disconnected once its messages are in the file (so that
    `end_released_streams` can end its threads).
    """
    import rerun as rr

    rec = rr.RecordingStream(application_id=application_id, recording_id=recording_id)
    if _has_blueprint_internals() and rec.is_enabled():
        _save_with_blueprint(rec, str(path), blueprint)
    else:  # the public call: same file, the blueprint stream's 2 threads stay
        rec.save(str(path), default_blueprint=blueprint)
    return rec


def end_released_streams() -> None:
    """End the threads of every Rerun stream that Python no longer refers to.

    Call after dropping the last reference to a disconnected stream. Flushes every live stream
    (blocking) and keeps the global data recording, which the SDK's sweep would unset.
    """
    import rerun as rr
    from rerun import bindings

    keep = rr.get_global_data_recording()
    try:
        bindings.flush_and_cleanup_orphaned_recordings()
    finally:
        if keep is not None:
            rr.set_global_data_recording(keep)


def _has_blueprint_internals() -> bool:
    """Whether this rerun-sdk has what `_save_with_blueprint` uses (checked, not assumed)."""
    import rerun.blueprint as rrb
    from rerun import bindings
    from rerun.recording_stream import RecordingStream

    return (hasattr(bindings, "new_blueprint") and hasattr(bindings, "save")
            and hasattr(RecordingStream, "_from_native") and hasattr(rrb.Blueprint, "_log_to_stream"))


def _save_with_blueprint(rec, path: str, blueprint) -> None:
    """``rec.save(path, default_blueprint=blueprint)``, keeping the blueprint stream to disconnect it.

    Mirrors ``rerun.blueprint.api.create_in_memory_blueprint`` and ``rerun.sinks.save``.
    """
    from rerun import bindings
    from rerun.recording_stream import RecordingStream

    stream = RecordingStream._from_native(bindings.new_blueprint(
        application_id=rec.get_application_id(), make_default=False, make_thread_default=False,
        default_enabled=True))
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint.to_blueprint()._log_to_stream(stream)
        storage = stream.memory_recording().storage
        bindings.save(path=path, default_blueprint=storage, recording=rec.to_native(), write_footer=True)
        del storage
    finally:
        stream.disconnect()  # drops the memory sink, and with it the sink's reference to the stream
