"""Mission time from the vehicles' boot-time stamps (SITL --speedup), on a hand-stepped wall clock."""
import pytest

from mtsp_mav.adapters.link.vehicle_clock import VehicleClock


class Wall:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def feed(clock: VehicleClock, wall: Wall, sysid: int, boot_s: float, speedup: float, wall_s: float, dt: float = 0.1):
    """The vehicle sends its boot time every `dt` wall seconds for `wall_s` seconds, living `speedup` times faster."""
    for _ in range(round(wall_s / dt)):
        wall.t += dt
        boot_s += dt * speedup
        clock.observe(sysid, round(boot_s * 1000))
    return boot_s


def test_bursts_of_late_packets_do_not_push_it_ahead_of_the_vehicle():
    wall = Wall()
    clock = VehicleClock(wall)
    clock.observe(1, 0)
    boot = 0.0
    for _ in range(40):         # 2x, but packets arrive in bursts: 0.6 s of silence, then three at once
        wall.t += 0.6
        clock.now()             # (the loop looks in between)
        for _ in range(3):
            boot += 0.4
            clock.observe(1, round(boot * 1000))
    assert clock.now() <= boot + 0.3 * 2.0 + 1e-6


def test_before_any_vehicle_it_is_wall_time():
    wall = Wall()
    clock = VehicleClock(wall)
    wall.t += 2.5
    assert clock.now() == pytest.approx(2.5)


def test_follows_a_vehicle_five_times_faster_than_the_wall():
    wall = Wall()
    clock = VehicleClock(wall)
    wall.t += 1.0
    clock.observe(1, 40_000)   # first heard 40 s after its boot, 1 s after the clock began
    feed(clock, wall, 1, 40.0, 5.0, 3.0)
    assert clock.now() == pytest.approx(1.0 + 15.0, abs=1e-6)
    assert clock.rate == pytest.approx(5.0, rel=1e-6)
    wall.t += 0.2          # between packets it runs on at the measured rate ...
    assert clock.now() == pytest.approx(17.0, abs=1e-6)
    wall.t += 5.0          # ... but not far past the latest stamp: a silent vehicle holds the clock
    assert clock.now() == pytest.approx(16.0 + 0.3 * 5.0, abs=1e-6)


def test_quiet_is_the_wall_time_since_the_last_stamp_while_the_clock_holds():
    wall = Wall()
    clock = VehicleClock(wall)
    assert clock.quiet_s() == 0.0
    feed(clock, wall, 1, 10.0, 4.0, 3.0)
    held = clock.now() + 0.3 * 4.0
    wall.t += 7.5
    assert clock.quiet_s() == pytest.approx(7.5)
    assert clock.now() == pytest.approx(held, abs=1e-6)   # mission time does not run on without the vehicles
    feed(clock, wall, 1, 50.0, 4.0, 0.1)
    assert clock.quiet_s() == pytest.approx(0.0)


def test_never_goes_backwards_and_survives_a_reboot():
    wall = Wall()
    clock = VehicleClock(wall)
    clock.observe(1, 10_000)
    feed(clock, wall, 1, 10.0, 2.0, 2.0)
    before = clock.now()
    clock.observe(1, 10_500)   # a late packet from the past changes nothing
    assert clock.now() == before
    wall.t += 0.5
    mid = clock.now()
    clock.observe(1, 300)      # rebooted: boot time starts again near 0
    assert clock.now() >= mid
    feed(clock, wall, 1, 0.3, 2.0, 1.0)
    assert clock.now() == pytest.approx(mid + 2.0, abs=0.25)


def test_follows_the_furthest_vehicle():
    wall = Wall()
    clock = VehicleClock(wall)
    clock.observe(1, 5_000)
    clock.observe(2, 90_000)
    b1, b2 = 5.0, 90.0
    for _ in range(20):
        wall.t += 0.1
        b1 += 0.3
        b2 += 0.3
        clock.observe(1, round(b1 * 1000))
        clock.observe(2, round(b2 * 1000))
    assert clock.now() == pytest.approx(6.0, abs=1e-6)


def test_only_the_named_vehicles_clocks_count():
    wall = Wall()
    clock = VehicleClock(wall, sysids=[1])
    clock.observe(1, 10_000)
    clock.observe(250, 900_000)     # some other system's boot time says nothing about the mission's
    feed(clock, wall, 250, 900.0, 50.0, 1.0)
    assert clock.now() == pytest.approx(0.3, abs=1e-6)   # vehicle 1 silent: runs on only MAX_AHEAD_S

