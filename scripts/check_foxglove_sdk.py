"""Check that the installed foxglove-sdk has everything snc-pipeline uses (pyproject pin).

Run with a given version on the path: ``pip install --no-deps --target /tmp/fg/V
foxglove-sdk==V; PYTHONPATH=/tmp/fg/V python scripts/check_foxglove_sdk.py``. Prints
``OK <version>`` or ``MISSING <what>`` and exits 0 or 1. Checked 2026-12-20: 0.16.6 has
no ``foxglove.messages``; 0.22.0 and 0.24.0 no ``start_server(message_backlog_size=)``;
0.25.0, 0.26.0 and 0.30.3 are OK (and pass tests/io/test_serve.py and tests/io/test_mcap.py),
hence the pin ``foxglove-sdk>=0.25.0``.

What is used: pipeline/io/protobuf_codec.py (``foxglove.messages``: Log, LogLevel,
Timestamp, ``Log.get_schema()``, ``encode()``) and pipeline/io/serve.py (Context, Channel,
Schema, start_server with playback_time_range, message_backlog_size and a ServerListener
subclass, PlaybackState/Status/Command, broadcast_time, broadcast_playback_state,
publish_status).
"""
import sys
import warnings
from importlib import metadata

try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import foxglove
        import foxglove.messages as fgm
    from foxglove.websocket import (Capability, PlaybackCommand, PlaybackState, PlaybackStatus,
                                    ServerListener, StatusLevel)
    sch = fgm.Log.get_schema(); bytes(sch.data); sch.name
    lv = [fgm.LogLevel.Unknown, fgm.LogLevel.Debug, fgm.LogLevel.Info, fgm.LogLevel.Warning, fgm.LogLevel.Error, fgm.LogLevel.Fatal]
    bytes(fgm.Log(timestamp=fgm.Timestamp(sec=1, nsec=2), level=lv[2], message="m", name="n", file="f", line=1).encode())
    class L(ServerListener):
        def on_subscribe(self, client, channel): pass
        def on_playback_control_request(self, req): return None
    ctx = foxglove.Context()
    ch = foxglove.Channel("/x", schema=foxglove.Schema(name="s", encoding="jsonschema", data=b"{}"), message_encoding="json", context=ctx)
    srv = foxglove.start_server(name="probe", host="127.0.0.1", port=0, capabilities=[Capability.Time, Capability.PlaybackControl],
                                server_listener=L(), playback_time_range=(1, 2), message_backlog_size=10, context=ctx)
    srv.port
    ch.log(b"{}", log_time=1)
    srv.broadcast_time(1)
    srv.broadcast_playback_state(PlaybackState(status=PlaybackStatus.Paused, current_time=1, playback_speed=1.0, did_seek=False, request_id=None))
    PlaybackStatus.Ended, PlaybackStatus.Playing, PlaybackCommand.Play
    srv.publish_status("x", StatusLevel.Warning)
    srv.stop()
    print("OK", metadata.version("foxglove-sdk"), foxglove.__file__)
except Exception as e:  # any missing piece: named, exit 1
    print("MISSING", type(e).__name__, e)
    sys.exit(1)
