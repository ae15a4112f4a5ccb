"""The tracker's input queue: a camera at 10 Hz, a tracker that needs 0.25 s a frame; whole logs."""

import simpy

from simulator.system.config import FramePolicy
from simulator.system.frame_queue import FrameQueue


def _run(size, policy, frames=6, period_s=0.1, track_s=0.25):
    env = simpy.Environment()
    log = []
    queue = FrameQueue(env, size, policy, lambda f, now: log.append(("skip", f, round(now, 9))))

    def camera():
        for i in range(frames):
            if env.now < i * period_s:
                yield env.timeout(i * period_s - env.now)
            yield from queue.put(i)
            log.append(("put", i, round(env.now, 9)))
        queue.close()

    def tracker():
        while (frame := (yield from queue.get())) is not None:
            yield env.timeout(track_s)
            log.append(("tracked", frame, round(env.now, 9)))

    env.process(camera())
    env.process(tracker())
    env.run()
    return log


def test_drop_oldest_keeps_the_freshest_frame():
    log = _run(1, FramePolicy.DROP_OLDEST)
    assert [e for e in log if e[0] != "put"] == [
        ("skip", 1, 0.2), ("tracked", 0, 0.25), ("skip", 3, 0.4), ("tracked", 2, 0.5), ("tracked", 4, 0.75),
        ("tracked", 5, 1.0),
    ]


def test_drop_newest_keeps_the_frame_that_waited():
    log = _run(1, FramePolicy.DROP_NEWEST)
    assert [e for e in log if e[0] != "put"] == [
        ("skip", 2, 0.2), ("tracked", 0, 0.25), ("skip", 4, 0.4), ("tracked", 1, 0.5), ("tracked", 3, 0.75),
        ("tracked", 5, 1.0),
    ]


def test_block_tracks_every_frame_and_makes_the_camera_wait():
    log = _run(1, FramePolicy.BLOCK)
    assert [e for e in log if e[0] == "tracked"] == [("tracked", i, 0.25 * (i + 1)) for i in range(6)]
    # frame 2 finds frame 1 waiting: the camera delivers it when the tracker takes frame 1 (t = 0.25)
    assert ("put", 2, 0.25) in log and not any(e[0] == "skip" for e in log)


def test_an_unbounded_queue_never_skips():
    log = _run(None, FramePolicy.DROP_OLDEST)
    assert [e[1] for e in log if e[0] == "tracked"] == list(range(6))
    assert [e for e in log if e[0] == "put"] == [("put", i, round(0.1 * i, 9)) for i in range(6)]
