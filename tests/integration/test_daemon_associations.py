"""Slow, silent and stalled DICOM peers never block scalestaind's port, and every one is freed on time.

One daemon with dicom.max_associations=6, dicom.association_timeout_seconds=8 and dicom.timeout_seconds=4,
checked with raw sockets (PS3.8 framing, and the Upper Layer client of test_daemon_malformed.py) and
DCMTK's echoscu:
1. three connections that sent 40 bytes of an A-ASSOCIATE-RQ and hold it, and two silent TCP connections:
   echoscu still succeeds, within 5 s (a functional bound: before, the accept loop read each request itself
   and one held request blocked every new association); the five count as handshakes in
   scalestain_dicom_associations{state="handshake"}; the daemon closes each of them between 8 s and 8 s plus
   a margin after it was opened, counting five scalestain_dicom_handshake_timeouts_total and logging
   event=handshake_failed for each.
2. six silent connections take every slot: /readyz answers 503 naming the dicom check and the slots,
   echoscu is rejected at once (A-ASSOCIATE-RJ, "Local Limit Exceeded"); once they are closed (by the
   test: a handshake whose peer closes ends at once), /readyz answers 200 and echoscu succeeds again.
3. an association that sent a C-STORE-RQ and then stalls in the middle of a P-DATA-TF PDU of its data set
   is closed by the daemon after dicom.timeout_seconds (4 s, plus a margin; before, DCMTK's 60 s socket
   timeout applied), and no association is left active.
Then a second daemon with dicom.bind=127.0.0.1: `ss -ltn` shows it listening on 127.0.0.1 only (the first
daemon, on the default, on 0.0.0.0), and the machine's non-loopback address (from `hostname -I`, when it has
one) refuses the connection while the first daemon answers there. A bind value that is no IPv4 address
stops start-up naming dicom.bind.
"""
import json
import os
import re
import select
import socket
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
from test_daemon_malformed import P_DATA_TF, UpperLayerClient, c_store_rq, data_set_of, events  # noqa: E402

MAX_ASSOCIATIONS = 6
# dicom.association_timeout_seconds: above ECHO_BOUND, so that an echo that waited for the held handshakes
# (served one after another, or only once they timed out) fails the bound.
ASSOCIATION_TIMEOUT = 8
DIMSE_TIMEOUT = 4        # dicom.timeout_seconds
ECHO_BOUND = 5.0         # seconds; echoscu normally answers in well under one
CLOSE_MARGIN = 3.0       # seconds a timeout may be late (the daemon looks at deadlines every 0.2 s)
SETTINGS = (f"dicom.max_associations={MAX_ASSOCIATIONS}", f"dicom.association_timeout_seconds={ASSOCIATION_TIMEOUT}",
            f"dicom.timeout_seconds={DIMSE_TIMEOUT}", "jobs.stable_seconds=3600")
WSI = "1.2.840.10008.5.1.4.1.1.77.1.6"
EXPLICIT_VR_LE = "1.2.840.10008.1.2.1"


def echo(port, address="127.0.0.1"):
    """(exit code, output, seconds) of one echoscu."""
    start = time.monotonic()
    r = subprocess.run(["echoscu", "-to", "20", "-aec", lib.DAEMON_AE, address, str(port)],
                       capture_output=True, text=True, timeout=60)
    return r.returncode, r.stdout + r.stderr, time.monotonic() - start


def partial_request(port):
    """A connection that sent the 6-byte header of an A-ASSOCIATE-RQ announcing 200 bytes and 34 of them."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(struct.pack(">BBI", 1, 0, 200) + struct.pack(">HH", 1, 0) + b"SCALESTAIN".ljust(16) + b"HOLDER"
              + bytes(8))
    return s


def silent(port):
    return socket.create_connection(("127.0.0.1", port), timeout=10)


def wait_closed(socks, opened, timeout):
    """Seconds from `opened` until the daemon closed each socket (None: still open at `timeout`)."""
    closed = {}
    deadline = opened + timeout
    while len(closed) < len(socks) and time.monotonic() < deadline:
        pending = [s for s in socks if s not in closed]
        readable, _, _ = select.select(pending, [], [], max(0.0, deadline - time.monotonic()))
        for s in readable:
            try:
                data = s.recv(4096)
            except OSError:
                data = b""
            if not data:
                closed[s] = time.monotonic() - opened
    return [closed.get(s) for s in socks]


def gauge(daemon, state):
    return daemon.metrics().get(f'scalestain_dicom_associations{{state="{state}"}}', 0.0)


def readyz(daemon):
    status, body = daemon.http("/readyz")
    return status, json.loads(body)


def listening_addresses(port):
    out = lib.run(["ss", "-Hltn", f"sport = :{port}"]).stdout
    return sorted({line.split()[3].rpartition(":")[0] for line in out.splitlines() if line.strip()})


def non_loopback_address():
    out = subprocess.run(["hostname", "-I"], capture_output=True, text=True).stdout.split()
    return next((a for a in out if re.fullmatch(r"\d+\.\d+\.\d+\.\d+", a) and not a.startswith("127.")), None)


def connects(address, port):
    try:
        socket.create_connection((address, port), timeout=3).close()
        return True
    except OSError:
        return False


def check_held_handshakes(daemon):
    port = daemon.dicom_port
    opened = time.monotonic()
    held = [partial_request(port) for _ in range(3)] + [silent(port) for _ in range(2)]
    code, output, seconds = echo(port)
    lib.check(code == 0, f"echoscu failed next to 5 held handshakes: {output}")
    lib.check(seconds < ECHO_BOUND, f"echoscu took {seconds:.1f} s next to 5 held handshakes (bound {ECHO_BOUND} s)")
    print(f"echoscu next to 3 partial requests and 2 silent connections: {seconds:.2f} s")
    handshakes = gauge(daemon, "handshake")
    lib.check(handshakes == 5, f"scalestain_dicom_associations{{state=\"handshake\"}} is {handshakes}, not 5")
    closed = wait_closed(held, opened, ASSOCIATION_TIMEOUT + CLOSE_MARGIN + 5)
    print(f"held handshakes closed after {['-' if c is None else round(c, 2) for c in closed]} s")
    for c in closed:
        lib.check(c is not None and ASSOCIATION_TIMEOUT - 0.5 <= c <= ASSOCIATION_TIMEOUT + CLOSE_MARGIN,
                  f"a held handshake was closed after {c} s, expected {ASSOCIATION_TIMEOUT} s "
                  f"(+{CLOSE_MARGIN}); all: {closed}")
    for s in held:
        s.close()
    lib.wait_until(lambda: gauge(daemon, "handshake") == 0, 5, "the handshake gauge back at 0")
    timeouts = daemon.metrics().get("scalestain_dicom_handshake_timeouts_total")
    lib.check(timeouts == 5, f"scalestain_dicom_handshake_timeouts_total is {timeouts}, not 5")
    failed = events(daemon, "handshake_failed")
    lib.check(len(failed) == 5 and all(e.get("timed_out") in ("true", True) for e in failed),
              f"expected 5 event=handshake_failed timed_out=true, got {failed}")


def check_saturation(daemon):
    port = daemon.dicom_port
    status, ready = readyz(daemon)
    lib.check(status == 200, f"/readyz answered {status} {ready} before saturation")
    held = [silent(port) for _ in range(MAX_ASSOCIATIONS)]
    opened = time.monotonic()
    lib.wait_until(lambda: gauge(daemon, "handshake") == MAX_ASSOCIATIONS, 5, "every slot taken by a handshake")
    status, ready = readyz(daemon)
    reasons = [f for f in ready.get("failing", []) if f.get("check") == "dicom"]
    lib.check(status == 503 and ready.get("ready") is False and reasons
              and f"all {MAX_ASSOCIATIONS} DICOM association slots are in use" in reasons[0].get("reason", ""),
              f"/readyz while saturated answered {status} {ready}")
    code, output, seconds = echo(port)
    lib.check(code != 0 and "Local Limit Exceeded" in output,
              f"echoscu over the limit: exit {code}, expected a rejection 'Local Limit Exceeded': {output}")
    lib.check(seconds < ECHO_BOUND, f"the rejection over the limit took {seconds:.1f} s")
    for s in held:
        s.close()
    lib.wait_until(lambda: readyz(daemon)[0] == 200, 5, "/readyz ready again once the slots are free")
    lib.check(time.monotonic() - opened < ASSOCIATION_TIMEOUT, "the slots were freed by the timeout, not the close")
    code, output, _ = echo(port)
    lib.check(code == 0, f"echoscu after the slots were freed failed: {output}")


def check_stalled_p_data(daemon, data_set, sop_uid):
    client = UpperLayerClient(daemon.dicom_port, "E2ESTALL", lib.DAEMON_AE, [WSI])
    pc_id = client.accepted[WSI]
    client._send_pdvs(pc_id, True, c_store_rq(WSI, sop_uid, 1))
    lib.wait_until(lambda: gauge(daemon, "active") == 1, 5, "the stalling association active")
    # A P-DATA-TF announcing a 4000-byte PDV of the data set, of which 1000 bytes are sent.
    fragment = data_set[:1000]
    client.sock.sendall(struct.pack(">BBI", P_DATA_TF, 0, 4006) + struct.pack(">IBB", 4002, pc_id, 0) + fragment)
    stalled = time.monotonic()
    client.sock.settimeout(None)
    closed = wait_closed([client.sock], stalled, 90)[0]
    print(f"association stalled mid-PDU closed after {closed} s (timeout_seconds {DIMSE_TIMEOUT})")
    lib.check(closed is not None and DIMSE_TIMEOUT - 0.5 <= closed <= DIMSE_TIMEOUT + CLOSE_MARGIN,
              f"the stalled association was closed after {closed} s, expected {DIMSE_TIMEOUT} s (+{CLOSE_MARGIN})")
    client.sock.close()
    lib.wait_until(lambda: gauge(daemon, "active") == 0 and daemon.metrics().get("scalestain_associations_active") == 0,
                   5, "no association left active")


def check_bind(args, procs, work, default_port):
    lib.check(listening_addresses(default_port) == ["0.0.0.0"],
              f"the default daemon listens on {listening_addresses(default_port)}, expected 0.0.0.0")
    storage = lib.fresh_dir(os.path.join(work, "storage_bound"))
    bound = lib.Daemon(args, procs, storage, settings=SETTINGS + ("dicom.bind=127.0.0.1",))
    addresses = listening_addresses(bound.dicom_port)
    lib.check(addresses == ["127.0.0.1"], f"dicom.bind=127.0.0.1 listens on {addresses}")
    other = non_loopback_address()
    if other:
        lib.check(connects(other, default_port), f"the default daemon is not reachable on {other}")
        lib.check(not connects(other, bound.dicom_port), f"dicom.bind=127.0.0.1 is reachable on {other}")
        print(f"dicom.bind=127.0.0.1 refuses connections on {other}")
    else:
        print("no non-loopback address on this machine: the bind address is checked with ss only")
    lib.check(bound.stop() == 0, "the bound daemon did not exit 0 after SIGTERM")
    r = subprocess.run([args.daemon, "--set", "dicom.bind=localhost", "--set", f"storage.path={storage}",
                        "--print-config"], capture_output=True, text=True, timeout=30)
    lib.check(r.returncode != 0 and "dicom.bind" in r.stderr and "IPv4" in r.stderr,
              f"dicom.bind=localhost: exit {r.returncode}, stderr {r.stderr!r}")


def body(args, procs):
    lib.require_tools("echoscu", "ss", "hostname")
    storage = lib.fresh_dir(os.path.join(args.work, "storage"))
    data_set, sop_uid = data_set_of(os.path.join(args.data, "dicom", "w2d_raw.dicom"))
    daemon = lib.Daemon(args, procs, storage, settings=SETTINGS)
    check_held_handshakes(daemon)
    check_saturation(daemon)
    check_stalled_p_data(daemon, data_set, sop_uid)
    check_bind(args, procs, args.work, daemon.dicom_port)
    lib.check(daemon.stop() == 0, "scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
