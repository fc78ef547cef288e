"""The datalink's snapshot/restore (the FMU's undo of a rejected step): exact, reusable,
and the same state get_state/set_state carry."""

from plant_models.datalink import Datalink, LinkParams

H = 1.0 / 80.0


def fly(link, n0, n):
    out = []
    for k in range(n0, n0 + n):
        t = k * H
        link.step(t, H, (200.0 * t, 10.0, 200.0, 0.0, 0.01 * t, 204.0, 0.0))
        out.append((link.message, link.time_of_validity, link.valid, link.sent, link.lost))
    return out


def test_a_restored_snapshot_continues_bit_for_bit_and_can_be_restored_again():
    link = Datalink(LinkParams(jitter=0.3, loss=0.3, outage_mean=1.0, correlation_time=3.0,
                               seed=9))
    fly(link, 0, 400)
    saved = link.snapshot()
    state = link.get_state()
    first = fly(link, 400, 400)
    for _ in range(2):
        link.restore(saved)
        assert link.get_state() == state
        assert fly(link, 400, 400) == first


def test_set_state_commits_what_a_snapshot_holds():
    p = LinkParams(jitter=0.2, loss=0.1, seed=4)
    link, other = Datalink(p), Datalink(p)
    fly(link, 0, 300)
    other.set_state(link.get_state())
    assert other.snapshot() == link.snapshot()
    assert fly(other, 300, 300) == fly(link, 300, 300)
