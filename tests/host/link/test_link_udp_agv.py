"""udp:// end to end: a simulated AGV behind a UDP socket that behaves like an XBee Wi-Fi
module in transparent mode (serial bytes out as datagrams to the host), run in real time,
with a stranger sending junk to the host port meanwhile."""

import socket
import threading
import time

from pipeless.session import make_sim, open_session


def _xbee(sim, robot_sock, host_addr, stop):
    t = sim.transport("agv1")
    t0 = time.monotonic()
    while not stop.is_set():
        try:
            while True:
                data, _ = robot_sock.recvfrom(2048)
                t.write(data)
        except BlockingIOError:
            pass
        sim.advance_to(time.monotonic() - t0)
        out = t.read()
        if out and host_addr[0] is not None:
            robot_sock.sendto(out, host_addr[0])
        time.sleep(0.002)


def test_client_over_udp_ignores_strangers():
    sim = make_sim(["agv1"])
    robot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot.bind(("127.0.0.1", 0))
    robot.setblocking(False)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    host_addr = [None]
    stop = threading.Event()
    th = threading.Thread(target=_xbee, args=(sim, robot, host_addr, stop), daemon=True)
    uri = f"udp://127.0.0.1:{robot.getsockname()[1]}?local=0&bind=127.0.0.1"
    try:
        with open_session([uri], connect=False) as s:
            c = s.client()
            host_addr[0] = c.transport.local_address     # the XBee's DL/DE setting
            th.start()
            for _ in range(5):   # junk from another address, even valid-looking frames
                stranger.sendto(b"\x02\x01\x01\x00" * 4, host_addr[0])
            s.connect()
            cmd = s.execute(c.move(60, 200), 5)
            assert cmd.event == "MOVE_DONE"
            assert c.transport.dropped_datagrams == 5
            assert c.stats.crc_errors == c.stats.decode_errors == 0
    finally:
        stop.set()
        if th.is_alive():
            th.join(2)
        sim.close()
        robot.close()
        stranger.close()
