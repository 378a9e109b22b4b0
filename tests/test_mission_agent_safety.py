"""The Zenoh agent processes apply the entry rule with their own readings (issue 24): with 5 %
misreadings and two confirming viewpoints an agent holds on cells its own belief does not admit,
logs each hold with its decision, and enters no cell the truth forbids it."""

import pytest

pytest.importorskip("zenoh")

from test_sharing_zenoh import NAMES, WORLD, missions  # noqa: E402


@pytest.fixture
def mission(tmp_path):
    yield from missions(tmp_path)


def _noisy_world(tmp_path):
    """The default truth world with 5 % misreadings and two confirming viewpoints (its demo keys
    dropped: the mission passes its own with --keys)."""
    lines = []
    for line in open(WORLD).read().splitlines():
        if line.startswith("sharing:"):
            line = ("sharing: {transport: inproc, encoding: delta, f_hz: 10, speed_cells_per_s: 1.0, sensor_radius: 1, "
                    "sensor_error: 0.05, sensor_confirmations: 2}")
        elif "auth: {key_file" in line:
            continue
        lines.append(line)
    path = tmp_path / "noisy.yaml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_agents_hold_on_cells_their_own_readings_leave_unconfirmed(mission, tmp_path):
    m = mission(world=_noisy_world(tmp_path))
    server = m.server("s", 200)
    agents = [m.agent(n, n, 150) for n in NAMES]
    for node in agents:
        node.wait()
    server.wait()
    out = {n: m.out(n) for n in NAMES}
    for n in NAMES:
        assert out[n]["violations"] == 0, (n, out[n]["holds"])
        for h in out[n]["holds"]:
            assert h["decision"] in ("detour", "viewpoint", "wait", "accept", "give up", "escape", "stranded")
            assert 0.0 <= h["admission"] <= 1.0
    holds = [h for n in NAMES for h in out[n]["holds"]]
    # each agent believes only its own readings: cells a misreading or a true difference left
    # unconfirmed are held (decisions logged), below the entry threshold or awaiting a viewpoint
    assert len(holds) >= 1
    assert any(h["decision"] in ("detour", "viewpoint") for h in holds)
