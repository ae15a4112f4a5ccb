"""The frontend replay cache: computed once, verified on every use, rebuilt when damaged."""

import numpy as np

from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import decode_keyframe
from simulator.system.replay_cache import frontend_replay, replay_key


def test_replay_is_reused_verified_and_rebuilt_when_corrupt(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path))
    seq = shared_data / "tum/fr1_desk_9"
    config = FrontendConfig()
    first = frontend_replay(seq, config, agent_id=0)
    assert first.n_frames == 9 and first.n_keyframes >= 1
    kf = decode_keyframe(first.packet(0))
    assert kf.agent_id == 0 and kf.seq == 0 and kf.timestamp_s == first.timestamps_s[0]
    entry = tmp_path / "frontend" / replay_key(seq, config, 0)
    packets = entry / "packets.bin"
    mtime = packets.stat().st_mtime_ns
    again = frontend_replay(seq, config, agent_id=0)
    assert packets.stat().st_mtime_ns == mtime  # reused, not rebuilt
    np.testing.assert_array_equal(again.poses, first.poses)
    data = bytearray(packets.read_bytes())
    data[100] ^= 0xFF
    packets.write_bytes(bytes(data))
    rebuilt = frontend_replay(seq, config, agent_id=0)
    assert rebuilt.packet(0) == first.packet(0)  # detected and rebuilt, identical
    np.testing.assert_array_equal(rebuilt.poses, first.poses)


def test_other_settings_or_agent_get_their_own_entry(shared_data):
    seq = shared_data / "tum/fr1_desk_9"
    keys = {
        replay_key(seq, FrontendConfig(), 0),
        replay_key(seq, FrontendConfig(), 1),
        replay_key(seq, FrontendConfig(n_features=500), 0),
    }
    assert len(keys) == 3
