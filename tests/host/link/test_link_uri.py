"""Transport URIs: every accepted form, and a clear LinkError for everything else."""

import pytest

from pipeless.link import LinkError, open_transport, parse_uri


def test_serial_path_with_baud():
    u = parse_uri("serial:///dev/ttyUSB0?baud=115200")
    assert (u.scheme, u.target, u.baud, u.is_pyserial_url) == ("serial", "/dev/ttyUSB0", 115200, False)


def test_serial_default_baud_is_create1_rate():
    assert parse_uri("serial:///dev/ttyACM0").baud == 57600


def test_serial_windows_port():
    assert parse_uri("serial://COM3").target == "COM3"


@pytest.mark.parametrize("uri,target", [
    ("serial://socket://10.0.0.5:7000", "socket://10.0.0.5:7000"),
    ("serial://rfc2217://bridge.local:2217", "rfc2217://bridge.local:2217"),
    ("serial://socket://10.0.0.5:7000?baud=57600&logging=debug", "socket://10.0.0.5:7000?logging=debug"),
])
def test_pyserial_url_forms_pass_through(uri, target):
    u = parse_uri(uri)
    assert u.is_pyserial_url and u.target == target


def test_udp_host_port_and_local():
    u = parse_uri("udp://192.168.1.101:3202?local=9750")
    assert (u.target, u.port, u.params["local"]) == ("192.168.1.101", 3202, "9750")


def test_sim_name():
    u = parse_uri("sim://agv1")
    assert (u.scheme, u.target) == ("sim", "agv1")


@pytest.mark.parametrize("uri,words", [
    ("", ["empty"]),
    ("/dev/ttyUSB0", ["not a transport URI", "serial:///dev/ttyUSB0"]),
    ("tcp://1.2.3.4:5", ["unknown transport scheme", "'tcp'"]),
    ("serial://", ["missing device path"]),
    ("serial:///dev/ttyUSB0?baud=fast", ["baud", "not an integer"]),
    ("serial:///dev/ttyUSB0?baud=0", ["baud=0", "outside"]),
    ("serial:///dev/ttyUSB0?speed=9600", ["unknown parameter", "speed"]),
    ("serial://telnet://host:23", ["unknown pyserial URL scheme", "telnet"]),
    ("serial://socket://host", ["socket://HOST:PORT"]),
    ("udp://192.168.1.101", ["udp://HOST:PORT"]),
    ("udp://192.168.1.101:99999", ["port", "1..65535"]),
    ("udp://192.168.1.101:x", ["port", "'x'"]),
    ("udp://10.0.0.1:5?local=-1", ["local", "outside"]),
    ("sim://", ["sim://NAME"]),
    ("sim://a/b", ["sim://NAME"]),
])
def test_bad_uris_name_the_uri_and_the_problem(uri, words):
    with pytest.raises(LinkError) as exc:
        parse_uri(uri)
    text = str(exc.value)
    assert text.startswith(repr(uri) if not uri else uri)
    for w in words:
        assert w in text


def test_missing_serial_port_is_a_clear_link_error(tmp_path):
    missing = tmp_path / "ttyNOPE"
    with pytest.raises(LinkError) as exc:
        open_transport(f"serial://{missing}")
    assert str(missing) in str(exc.value) and "cannot open" in str(exc.value)


def test_refused_socket_bridge_is_a_clear_link_error():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()   # nobody listens there now
    with pytest.raises(LinkError) as exc:
        open_transport(f"serial://socket://127.0.0.1:{port}")
    assert f"socket://127.0.0.1:{port}" in str(exc.value)


def test_unresolvable_udp_host():
    with pytest.raises(LinkError) as exc:
        open_transport("udp://no-such-host.invalid:3202?local=0")
    assert "cannot resolve" in str(exc.value)


def test_sim_uri_without_a_simulator():
    with pytest.raises(LinkError) as exc:
        open_transport("sim://agv1")
    assert "sim://agv1" in str(exc.value) and "open_session" in str(exc.value)


def test_vda5050_vehicle_on_a_broker():
    u = parse_uri("vda5050://create-1@10.0.0.5:1883")
    assert (u.scheme, u.target, u.host, u.port, u.manufacturer) == (
        "vda5050", "create-1", "10.0.0.5", 1883, "pipeless")
    assert u.broker == "mqtt://10.0.0.5:1883"
    assert parse_uri("vda5050://c1@[::1]:1884?manufacturer=acme").broker == "mqtt://[::1]:1884"
    assert parse_uri("vda5050://c1@[::1]:1884?manufacturer=acme").manufacturer == "acme"


@pytest.mark.parametrize("uri,needle", [
    ("vda5050://10.0.0.5:1883", "SERIAL@HOST:PORT"),
    ("vda5050://@10.0.0.5:1883", "SERIAL@HOST:PORT"),
    ("vda5050://c/1@10.0.0.5:1883", "serial number 'c/1'"),
    ("vda5050://c#1@10.0.0.5:1883", "found #"),
    ("vda5050://c1@10.0.0.5", "broker's host and port"),
    ("vda5050://c1@10.0.0.5:99999", "1..65535"),
    ("vda5050://c1@host:1883?manufacturer=a+b", "manufacturer"),
    ("vda5050://c1@host:1883?qos=1", "unknown parameter"),
])
def test_vda5050_bad_forms_say_what_is_wrong(uri, needle):
    with pytest.raises(LinkError) as exc:
        parse_uri(uri)
    assert uri in str(exc.value) and needle in str(exc.value)


def test_vda5050_has_no_transport_of_ours():
    with pytest.raises(LinkError, match="orders through its broker"):
        open_transport("vda5050://c1@127.0.0.1:1883")
