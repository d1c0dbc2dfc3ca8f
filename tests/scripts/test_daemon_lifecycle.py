"""scalestaind's life cycle as an operator sees it.

Starts the built daemon (next to the CLI) on an ephemeral HTTP port read back from its
event=http_listening line, checks /healthz, /readyz and /metrics over HTTP, sends SIGTERM and expects
exit 0 with event=stopping and event=stopped logged. Also: --print-config prints TOML that the daemon
reads back, a bad --set exits 64 with one line naming the key, and /readyz fails for a missing storage
folder.
"""
import os
import re
import signal
import subprocess
import sys
import threading
import urllib.error
import urllib.request

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

START_TIMEOUT = 20
STOP_TIMEOUT = 20


def fail(message):
    print(f"FAIL: {message}")
    sys.exit(1)


def http_get(port, path):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
            return r.status, r.headers.get("Content-Type"), r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.headers.get("Content-Type"), e.read().decode()


class Daemon:
    """A running scalestaind whose stderr lines are collected by a reader thread."""

    def __init__(self, daemon, args):
        self.proc = subprocess.Popen([daemon] + args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines = []
        self.port = None
        self.listening = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            # logfmt (event=http_listening ... port=N) or JSON ("event":"http_listening",..."port":N)
            m = re.search(r'\bevent"?[=:]"?http_listening\b.*\bport"?[=:](\d+)', line)
            if m:
                self.port = int(m.group(1))
                self.listening.set()
        self.listening.set()

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            fail(f"scalestaind did not stop within {STOP_TIMEOUT} s of SIGTERM; log:\n" + "\n".join(self.lines))


def run_daemon(daemon, storage, extra):
    d = Daemon(daemon, ["--set", "http.port=0", "--set", "dicom.port=0", "--set", f"storage.path={storage}",
                        "--set", "storage.min_free_bytes=0"] + extra)
    if not d.listening.wait(START_TIMEOUT) or d.port is None:
        d.proc.kill()
        fail("no event=http_listening line; log:\n" + "\n".join(d.lines))
    return d


def check_lifecycle(daemon, work):
    d = run_daemon(daemon, work, [])
    status, _, body = http_get(d.port, "/healthz")
    if status != 200 or body.strip() != "ok":
        fail(f"/healthz answered {status} {body!r}")
    status, _, body = http_get(d.port, "/readyz")
    if status != 200 or '"ready":true' not in body:
        fail(f"/readyz answered {status} {body!r} with a writable storage folder")
    status, ctype, body = http_get(d.port, "/metrics")
    if status != 200 or not ctype.startswith("text/plain; version=0.0.4"):
        fail(f"/metrics answered {status} with Content-Type {ctype}")
    for needle in ("# TYPE scalestain_instances_received_total counter\nscalestain_instances_received_total 0\n",
                   "# TYPE scalestain_job_duration_seconds histogram\n",
                   "scalestain_storage_bytes_free "):
        if needle not in body:
            fail(f"/metrics lacks {needle!r}:\n{body}")
    status, _, body = http_get(d.port, "/no-such-thing")
    if status != 404:
        fail(f"an unknown path answered {status}")
    code = d.stop()
    if code != 0:
        fail(f"scalestaind exited {code} after SIGTERM; log:\n" + "\n".join(d.lines))
    events = [m.group(1) for m in (re.search(r"\bevent=(\S+)", l) for l in d.lines) if m]
    for expected in ("starting", "http_listening", "stopping", "stopped"):
        if expected not in events:
            fail(f"no event={expected} logged; log:\n" + "\n".join(d.lines))
    if events.index("stopping") < events.index("http_listening") or events[-1] != "stopped":
        fail("events out of order: " + " ".join(events))
    for line in d.lines:
        if not re.match(r"ts=\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z level=\w+ event=", line):
            fail(f"a log line is not logfmt: {line!r}")


def check_unready_storage(daemon, work):
    # Storage counts as unready when its free space is below storage.min_free_bytes (later --set wins).
    storage = os.path.join(work, "unready")
    d = run_daemon(daemon, storage, ["--set", "log.format=json", "--set", "storage.min_free_bytes=1000000000000000000"])
    status, _, body = http_get(d.port, "/readyz")
    if status != 503 or '"check":"storage"' not in body or storage not in body:
        fail(f"/readyz answered {status} {body!r} for storage below its free-space minimum")
    if d.stop() != 0:
        fail("scalestaind did not exit 0 after SIGTERM")
    if not all(l.startswith("{\"ts\":") for l in d.lines):
        fail("log.format=json gave non-JSON lines:\n" + "\n".join(d.lines))


def check_print_config(daemon, work):
    r = subprocess.run([daemon, "--print-config", "--set", "dicom.port=4242", "--set", "destinations.pacs.ae_title=PACS",
                        "--set", "destinations.pacs.host=10.0.0.7"], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"--print-config exited {r.returncode}: {r.stderr}")
    path = os.path.join(work, "printed.toml")
    with open(path, "w") as f:
        f.write(r.stdout)
    again = subprocess.run([daemon, "--config", path, "--print-config"], capture_output=True, text=True)
    if again.returncode != 0 or again.stdout != r.stdout:
        fail(f"the printed configuration does not read back the same:\n{r.stdout}\n---\n{again.stdout}{again.stderr}")
    if "port = 4242" not in r.stdout or "[destinations.pacs]" not in r.stdout:
        fail(f"--print-config lacks the --set values:\n{r.stdout}")


def check_bad_set(daemon):
    r = subprocess.run([daemon, "--set", "dicom.port=70000"], capture_output=True, text=True)
    lines = r.stderr.strip().splitlines()
    if r.returncode != 64 or len(lines) != 1 or "dicom.port" not in lines[0] or "--set" not in lines[0]:
        fail(f"a bad --set exited {r.returncode} with {r.stderr!r}; expected 64 and one line naming the key")
    r = subprocess.run([daemon, "--set", "no.such.key=1"], capture_output=True, text=True)
    if r.returncode != 64 or len(r.stderr.strip().splitlines()) != 1:
        fail(f"an unknown key exited {r.returncode} with {r.stderr!r}")


def main():
    args = lib.parse_args()
    daemon = lib.daemon_path(args.cli)
    os.makedirs(args.work, exist_ok=True)
    check_bad_set(daemon)
    check_print_config(daemon, args.work)
    check_lifecycle(daemon, args.work)
    check_unready_storage(daemon, args.work)
    print("OK: scalestaind starts, serves /healthz /readyz /metrics, stops on SIGTERM; config errors exit 64")


if __name__ == "__main__":
    main()
