"""The bridge's parameters: node ids are integers; the backend names an installed bus, no list."""

from scara_hardware.bridge_settings import default_parameters, SPECS

SPEC = {s.name: s for s in SPECS}


def test_the_drives_node_ids_are_an_integer_array_of_two_in_0_127():
    s = SPEC['node_ids']
    assert (s.kind, s.length, s.lo, s.hi) == ('int_array', 2, 0, 127)
    assert default_parameters()['node_ids'] == [0, 0]  # "the bus file's"


def test_the_backend_is_any_installed_bus_and_link_by_default():
    s = SPEC['backend']
    assert s.kind == 'string' and s.choices == () and s.read_only
    assert default_parameters()['backend'] == 'link'
