"""scalestaind's life cycle as an operator sees it.

Starts the built daemon on an ephemeral HTTP port read back from its event=http_listening line, checks
/healthz, /readyz and /metrics over HTTP, sends SIGTERM and expects exit 0 with event=stopping and
event=stopped logged. Also: --print-config prints TOML that the daemon reads back, a bad --set exits 64 with
one line naming the key, and /readyz fails for a storage folder below its free-space minimum.
"""
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402


def check_lifecycle(args, procs, work):
    d = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), wait_dicom=False)
    status, body = d.http("/healthz")
    if status != 200 or body.strip() != "ok":
        lib.fail(f"/healthz answered {status} {body!r}")
    status, body = d.http("/readyz")
    if status != 200 or '"ready":true' not in body:
        lib.fail(f"/readyz answered {status} {body!r} with a writable storage folder")
    status, ctype, body = d.http_response("/metrics")
    if status != 200 or not ctype.startswith("text/plain; version=0.0.4"):
        lib.fail(f"/metrics answered {status} with Content-Type {ctype}")
    for needle in ("# TYPE scalestain_instances_received_total counter\nscalestain_instances_received_total 0\n",
                   "# TYPE scalestain_job_duration_seconds histogram\n",
                   "scalestain_storage_bytes_free "):
        if needle not in body:
            lib.fail(f"/metrics lacks {needle!r}:\n{body}")
    status, _ = d.http("/no-such-thing")
    if status != 404:
        lib.fail(f"an unknown path answered {status}")
    code = d.stop()
    if code != 0:
        lib.fail(f"scalestaind exited {code} after SIGTERM; log:\n" + d.log())
    events = d.events()
    for expected in ("starting", "http_listening", "stopping", "stopped"):
        if expected not in events:
            lib.fail(f"no event={expected} logged; log:\n" + d.log())
    if events.index("stopping") < events.index("http_listening") or events[-1] != "stopped":
        lib.fail("events out of order: " + " ".join(events))
    for line in d.lines:
        if not re.match(r"ts=\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z level=\w+ event=", line):
            lib.fail(f"a log line is not logfmt: {line!r}")


def check_unready_storage(args, procs, work):
    # Storage counts as unready when its free space is below storage.min_free_bytes (later --set wins).
    storage = os.path.join(work, "unready")
    d = lib.Daemon(args, procs, storage, settings=["log.format=json", "storage.min_free_bytes=1000000000000000000"],
                   wait_dicom=False)
    status, body = d.http("/readyz")
    if status != 503 or '"check":"storage"' not in body or storage not in body:
        lib.fail(f"/readyz answered {status} {body!r} for storage below its free-space minimum")
    if d.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")
    if not all(line.startswith("{\"ts\":") for line in d.lines):
        lib.fail("log.format=json gave non-JSON lines:\n" + d.log())


def check_print_config(args, work):
    r = lib.run([args.daemon, "--print-config", "--set", "dicom.port=4242", "--set", "destinations.pacs.ae_title=PACS",
                 "--set", "destinations.pacs.host=10.0.0.7"])
    path = os.path.join(work, "printed.toml")
    with open(path, "w") as f:
        f.write(r.stdout)
    again = lib.run([args.daemon, "--config", path, "--print-config"], check=False)
    if again.returncode != 0 or again.stdout != r.stdout:
        lib.fail(f"the printed configuration does not read back the same:\n{r.stdout}\n---\n{again.stdout}{again.stderr}")
    if "port = 4242" not in r.stdout or "[destinations.pacs]" not in r.stdout:
        lib.fail(f"--print-config lacks the --set values:\n{r.stdout}")


def check_bad_set(args):
    r = lib.run([args.daemon, "--set", "dicom.port=70000"], check=False)
    lines = r.stderr.strip().splitlines()
    if r.returncode != 64 or len(lines) != 1 or "dicom.port" not in lines[0] or "--set" not in lines[0]:
        lib.fail(f"a bad --set exited {r.returncode} with {r.stderr!r}; expected 64 and one line naming the key")
    r = lib.run([args.daemon, "--set", "no.such.key=1"], check=False)
    if r.returncode != 64 or len(r.stderr.strip().splitlines()) != 1:
        lib.fail(f"an unknown key exited {r.returncode} with {r.stderr!r}")


def body(args, procs):
    work = lib.fresh_dir(args.work)
    check_bad_set(args)
    check_print_config(args, work)
    check_lifecycle(args, procs, work)
    check_unready_storage(args, procs, work)
    print("scalestaind starts, serves /healthz /readyz /metrics, stops on SIGTERM; config errors exit 64")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
