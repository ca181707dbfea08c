"""The CANopen master against the strict CiA 402 emulator in one process (a virtual bus)."""

import pytest
from scara_cia402.bus import apply_overrides, default_bus_file, default_eds, load_bus
from scara_cia402.bus import load_object_dictionary
from scara_cia402.drive_profile import State


class InProcess:
    """The CANopen master and the strict emulator in this process, on a virtual bus of its own."""

    def __init__(self) -> None:
        import time

        import can
        from scara_cia402.master import CanopenBackend
        from scara_fake_hardware.cia402_emulator import Cia402Emulator
        from scara_model import load_model

        model = load_model()
        channel = f'canopen-test-{time.monotonic_ns()}'
        bus = apply_overrides(
            load_bus(default_bus_file()),
            {'can_interface': 'virtual', 'can_channel': channel},
            str(default_eds()),
        )
        ods = [load_object_dictionary(d.eds, d.node_id)[0] for d in bus.drives]
        self.emulator_bus = can.Bus(interface='virtual', channel=channel)
        self.emulator = Cia402Emulator(self.emulator_bus, log=lambda text: None)
        self.emulator.boot()
        self.threads = self.emulator.start()
        self.faults, self.errors, self.want = [], [], ['enabled']
        self.backend = CanopenBackend(
            bus,
            ods,
            counts_per_rev=[j.counts_per_rev for j in model.joints],
            signs=[1, 1],
            offsets=[0.0, 0.0],
            torque_limits=model.torque_limits,
            sample_time=model.sample_time,
            on_sample=lambda sample, now: None,
            on_up=lambda: None,
            on_lost=lambda why: None,
            on_fault=self.on_fault,
            on_error=self.errors.append,
            want=lambda: self.want[0],
        )
        self.backend.start()

    def on_fault(self, kind, text):
        self.faults.append((kind, text))
        self.want.insert(0, 'quick_stop')  # as the bridge's safety rules answer a fault

    def enabled(self) -> bool:
        return self.backend.up and all(
            d.state is State.OPERATION_ENABLED for d in self.backend.drives
        )

    def close(self) -> None:
        self.backend.stop()
        self.backend.close()
        self.emulator.stop()
        for t in self.threads:
            t.join(timeout=2.0)
        self.emulator_bus.shutdown()


@pytest.fixture
def inprocess():
    setup = InProcess()
    yield setup
    setup.close()


def test_a_bus_whose_send_raises_is_a_fault_the_sync_thread_survives_and_recovers(inprocess):
    """Bus-off (SocketCAN raises CanOperationError on send): counted, latched, recovered."""
    import threading

    import can
    from scara_hardware.testing import wait_for

    t, backend = inprocess, inprocess.backend
    assert wait_for(t.enabled, 10.0), backend.figures()
    backend.send_command((100, 10), True)
    real_send = backend.network.bus.send
    failing = threading.Event()
    failing.set()

    def send(msg, timeout=None):
        if failing.is_set():
            raise can.CanOperationError('Transmit buffer full (bus-off)')
        return real_send(msg, timeout)

    backend.network.bus.send = send
    assert wait_for(lambda: t.faults, 2.0)
    assert t.faults[0][0] == 'can_bus' and 'CAN transmit failed' in t.faults[0][1], t.faults
    # The drives no longer hear the master's heartbeat: each stops itself (0x6007).
    drives = t.emulator.drives.values()
    assert wait_for(
        lambda: not any(d.sm.state is State.OPERATION_ENABLED for d in drives), 1.0
    ), [d.sm.state for d in drives]
    failing.clear()
    syncs = backend.counts['syncs']
    assert wait_for(lambda: backend.counts['syncs'] > syncs + 20, 2.0), backend.figures()
    assert backend._thread.is_alive() and backend.counts['tx_errors'] > 0
    assert any('sends again' in e for e in t.errors), t.errors
    assert not any('internal error' in e for e in t.errors), t.errors
    assert all(kind != 'internal' for kind, _ in t.faults), t.faults


def test_a_drive_out_of_its_mode_gets_no_torque_and_is_a_fault(inprocess):
    from scara_hardware.testing import wait_for

    t, backend = inprocess, inprocess.backend
    assert wait_for(t.enabled, 10.0), backend.figures()
    backend.send_command((100, 10), True)
    assert wait_for(lambda: t.emulator.drives[2].target == 10, 1.0)
    t.emulator.drives[2].mode = 0  # as if the drive left cyclic synchronous torque (0x6061)
    assert wait_for(lambda: t.faults, 1.0)
    assert t.faults[0] == ('drive', 'drive 2 (joint 2) mode display 0, not 10 (CST)'), t.faults
    assert wait_for(lambda: t.emulator.drives[2].target == 0, 1.0)  # no torque sent to it
