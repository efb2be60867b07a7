"""Serve an MCAP log to the Foxglove app over its WebSocket protocol, with playback control.

Uses foxglove-sdk (a dependency of the package; the extra ``serve`` names it too):
``foxglove.start_server(playback_time_range=..., capabilities=[Time,
PlaybackControl], server_listener=...)``, with :class:`SNC_LISTENER_BASE`
(``foxglove.websocket.ServerListener``) as the listener's base, so every callback the
SDK makes has an answer. The SDK forwards the app's playback bar (play, pause, speed,
seek) to ``on_playback_control_request``; this module answers with a ``PlaybackState``
and publishes the log's messages paced at the requested speed, broadcasting the
playback time. The server binds to 127.0.0.1 unless another host is given.

Start: the server prints its ``ws://`` address and waits. Playback starts
:data:`SETTLE_S` after the first client subscribes to a channel (the app subscribes
to all the channels its panels show in one request; the pause lets the last of them
arrive), or at once with ``start_now``. At the end of the log it stays open (the app
can seek back) or, with ``loop``, starts again from the first message.

The oldest version of foxglove-sdk with everything used here and in
:mod:`pipeline.io.protobuf_codec` (``foxglove.messages``, ``PlaybackControl``,
``playback_time_range``, ``message_backlog_size``) is the pin in pyproject.toml.

The playback logic is :class:`LogPlayer`, independent of the server and of the
wall clock (injectable), so it is tested without a network.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from pipeline.io.replay import TruncatedLogError, replay

__all__ = ["LogPlayer", "serve_log", "SETTLE_S", "BACKLOG_MESSAGES"]

#: Seconds between the first client's first subscription and the start of playback.
SETTLE_S = 0.5
#: Messages the server buffers per client before it drops the oldest (the SDK's default
#: of 1024 is less than one instant of a default-run log: 549 channels start together).
BACKLOG_MESSAGES = 1 << 16


class LogPlayer:
    """Playback cursor over an MCAP log: play, pause, speed, seek.

    Parameters
    ----------
    path : str or Path
        MCAP file.
    topics : sequence of str, optional
        Topics to play.
    start, end : float, optional
        Window in seconds from the first message (as :func:`pipeline.io.replay.replay`).
    speed : float
        Initial multiple of real time.
    clock : callable
        Monotonic wall clock, seconds.
    playing : bool
        Start playing (True) or paused at the first message.
    """

    def __init__(self, path, topics: Sequence[str] | None = None, start=None, end=None, speed: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, playing: bool = True):
        if not (speed > 0):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.path, self.topics, self.end = str(path), topics, end
        self.clock = clock
        self.error: TruncatedLogError | None = None
        #: topic -> (message encoding, (schema name, encoding, data) or None), in first-message order
        self.channels: dict[str, tuple[str, tuple[str, str, bytes] | None]] = {}
        first_ns = last_ns = None
        #: messages within the topics and the window
        self.n_messages = 0
        for rec in self._iter(start):  # one pass for the time range and channels of the chosen topics
            if first_ns is None:
                first_ns = rec["log_time_ns"]
            last_ns = rec["log_time_ns"]
            self.n_messages += 1
            self.channels.setdefault(rec["topic"], (rec["message_encoding"], rec["schema"]))
        if first_ns is None:
            raise ValueError(f"path has no messages to play (topics={topics!r}): {self.path!r}")
        self.first_ns, self.t_end_ns = first_ns, last_ns
        # origin of replay()'s start/end: the log's first message over all topics
        self._log_t0_ns = self._log_origin()
        self.speed = float(speed)
        self.playing = bool(playing)
        self._seek(self.first_ns)

    # -- set-up helpers --------------------------------------------------------
    def _iter(self, start_s) -> Iterator[dict[str, Any]]:
        try:
            yield from replay(self.path, self.topics, start_s, self.end, payload=True)
        except TruncatedLogError as exc:
            self.error = exc

    def _log_origin(self) -> int:
        try:
            return next(iter(replay(self.path)))["log_time_ns"]
        except TruncatedLogError:
            return self.first_ns

    def _seek(self, t_ns: int) -> None:
        t_ns = min(max(int(t_ns), self.first_ns), self.t_end_ns)
        self._it = self._iter(max(t_ns - self._log_t0_ns, 0) / 1e9)
        self._next = next(self._it, None)
        self.cursor_ns = t_ns
        self._wall_ref = self.clock()

    # -- control ---------------------------------------------------------------
    def now_ns(self) -> int:
        """Current playback time (advances with the wall clock while playing)."""
        if not self.playing:
            return self.cursor_ns
        return min(self.cursor_ns + int((self.clock() - self._wall_ref) * self.speed * 1e9), self.t_end_ns)

    def play(self) -> None:
        """Resume playback from the current playback time."""
        if not self.playing:
            self._wall_ref = self.clock()
            self.playing = True

    def pause(self) -> None:
        """Hold the playback time where it is."""
        if self.playing:
            self.cursor_ns = self.now_ns()
            self.playing = False

    def set_speed(self, speed: float) -> None:
        """Play at ``speed`` times real time from now on."""
        if not (speed > 0):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.cursor_ns, self._wall_ref = self.now_ns(), self.clock()
        self.speed = float(speed)

    def seek(self, t_ns: int) -> None:
        """Jump to absolute log time ``t_ns``; keeps the play/pause state."""
        self._seek(t_ns)

    @property
    def ended(self) -> bool:
        """Every message has been released."""
        return self._next is None

    def due(self) -> list[dict[str, Any]]:
        """Records whose log time has been reached by the playback time, in order."""
        now = self.now_ns()
        out = []
        while self._next is not None and self._next["log_time_ns"] <= now:
            out.append(self._next)
            self._next = next(self._it, None)
        return out


def serve_log(
    path,
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    topics: Sequence[str] | None = None,
    start: float | None = None,
    end: float | None = None,
    speed: float = 1.0,
    start_now: bool = False,
    loop: bool = False,
    run_for_s: float | None = None,
    on_started: Callable[[Any], None] | None = None,
    announce: Callable[[str], None] | None = None,
) -> None:
    """Serve ``path`` to the Foxglove app until interrupted (or for ``run_for_s`` seconds).

    In the app: "Open connection", "Foxglove WebSocket", the ``ws://<host>:<port>``
    address ``announce`` is given; the playback bar's play, pause, speed and seek act
    on the log. Schemas and channels are those of the MCAP file; messages are re-sent
    as stored (JSON or protobuf bytes) with their original log times (ns).

    Parameters
    ----------
    start_now : bool
        Play at once instead of waiting for the first client's subscription.
    loop : bool
        Start again from the first message when the log ends.
    on_started : callable, optional
        Called with the SDK's server once it listens (``server.port``: the port bound,
        useful with ``port=0``).
    announce : callable, optional
        Receives the status lines (address, waiting, playing, ended); `snc replay`
        prints them on stderr.
    """
    import foxglove
    from foxglove.websocket import (Capability, PlaybackCommand, PlaybackState, PlaybackStatus,
                                    ServerListener, StatusLevel)

    say = announce or (lambda line: None)
    player = LogPlayer(path, topics, start, end, speed, playing=start_now)
    lock = threading.Lock()
    subscribed = threading.Event()
    ctx = foxglove.Context()
    channels: dict[str, Any] = {}
    for topic, (encoding, sch) in player.channels.items():
        schema = None if sch is None else foxglove.Schema(name=sch[0], encoding=sch[1], data=sch[2])
        channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding=encoding, context=ctx)

    def state(request_id=None, did_seek=False):
        status = PlaybackStatus.Ended if player.ended else (PlaybackStatus.Playing if player.playing else PlaybackStatus.Paused)
        return PlaybackState(status=status, current_time=player.now_ns(), playback_speed=player.speed, did_seek=did_seek, request_id=request_id)

    class Listener(ServerListener):
        """The SDK's listener (default answers to every callback) with playback control
        and the first subscription as the start signal."""

        def on_subscribe(self, client, channel) -> None:
            subscribed.set()

        def on_playback_control_request(self, req):
            with lock:
                if req.playback_speed and req.playback_speed > 0:
                    player.set_speed(req.playback_speed)
                if req.seek_time is not None:
                    player.seek(req.seek_time)
                if req.playback_command == PlaybackCommand.Play:
                    player.play()
                else:
                    player.pause()
                return state(req.request_id, req.seek_time is not None)

    if not (isinstance(port, int) and 0 <= port <= 65535):
        raise ValueError(f"--port must be 0..65535 (0: any free port), got {port!r}")
    try:
        server = foxglove.start_server(
            name=f"snc replay {Path(path).name}",
            host=host,
            port=port,
            capabilities=[Capability.Time, Capability.PlaybackControl],
            server_listener=Listener(),
            playback_time_range=(player.first_ns, player.t_end_ns),
            message_backlog_size=BACKLOG_MESSAGES,
            context=ctx,
        )
    except RuntimeError as exc:  # the SDK's FoxgloveError: port in use, bad address
        reason = str(exc).removeprefix("FoxgloveError: ").splitlines()[0]
        raise OSError(f"cannot serve on {host}:{port}: {reason}") from None
    url = f"ws://{host}:{server.port}"
    span = (player.t_end_ns - player.first_ns) / 1e9
    say(f"serving {Path(path).name}: {player.n_messages} messages on {len(channels)} topics, "
        f"{span:.3f} s of log")
    say("playing at once (--start-now)" if start_now else
        "waiting for the first client to subscribe (--start-now plays at once); ctrl-C stops")
    say(f"in Foxglove: Open connection > Foxglove WebSocket > {url}")
    if on_started is not None:
        on_started(server)
    t_stop = None if run_for_s is None else time.monotonic() + run_for_s
    started, t_play, was_ended = start_now, None, False
    try:
        while t_stop is None or time.monotonic() < t_stop:
            with lock:
                if not started and subscribed.is_set():
                    t_play = t_play or time.monotonic() + SETTLE_S
                    if time.monotonic() >= t_play:
                        started = True
                        player.play()
                        server.broadcast_playback_state(state(""))
                        say(f"a client subscribed: playing at {player.speed:g} x real time")
                if started:
                    for rec in player.due():
                        channels[rec["topic"]].log(rec["payload"], log_time=rec["log_time_ns"])
                    server.broadcast_time(player.now_ns())
                    if player.ended and not was_ended:
                        server.broadcast_playback_state(state(""))
                        if player.error is not None:
                            server.publish_status(str(player.error), StatusLevel.Warning)
                        if loop:
                            player.seek(player.first_ns)
                            player.play()
                            server.broadcast_playback_state(state("", did_seek=True))
                        else:
                            say("the log has ended; the app can seek back (ctrl-C stops)")
                    was_ended = player.ended
            time.sleep(0.01)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
