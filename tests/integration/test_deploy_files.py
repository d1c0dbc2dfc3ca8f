"""The files of deploy/ checked with the tools that consume them.

- Prometheus: `promtool check config` on the scrape configuration, `promtool check rules` on the alerts,
  and `promtool test rules` on deploy/prometheus/scalestain-alerts.test.yml (each alert fires on a series
  that should raise it and stays silent on a healthy one); every metric an alert uses is one the daemon
  exports (its /metrics, started here on an empty storage folder).
- systemd: `systemd-analyze verify` on deploy/scalestaind.service with ExecStart pointed at the built daemon
  (the unit names /usr/local/bin/scalestaind, absent on a build machine), plus the hardening the unit must
  keep.
- Orthanc: deploy/orthanc/orthanc.json is JSON with a DicomModalities entry for the daemon's AE title and port.
- deploy/demo.sh parses (bash -n).
A missing tool (promtool, systemd-analyze) fails the test.
"""
import json
import os
import re
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

DEPLOY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "deploy")
UNIT_MUST_HAVE = ["User=scalestain", "StateDirectory=scalestain", "ProtectSystem=strict", "ProtectHome=yes",
                  "PrivateTmp=yes", "NoNewPrivileges=yes", "CapabilityBoundingSet=", "Restart=on-failure",
                  "KillSignal=SIGTERM", "ReadWritePaths=/var/lib/scalestain",
                  "ExecStart=/usr/local/bin/scalestaind --config /etc/scalestain/scalestaind.toml"]


def check_prometheus(args, procs, work):
    prom = os.path.join(DEPLOY, "prometheus")
    if shutil.which("promtool") is None:
        lib.fail("promtool not installed (apt-get install prometheus)")
    lib.run(["promtool", "check", "config", "scalestain-scrape.yml"], cwd=prom)
    lib.run(["promtool", "check", "rules", "scalestain-alerts.yml"], cwd=prom)
    lib.run(["promtool", "test", "rules", "scalestain-alerts.test.yml"], cwd=prom)
    with open(os.path.join(prom, "scalestain-alerts.yml")) as f:
        used = set(re.findall(r"\b(scalestain_[a-z_]+)", f.read()))
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), wait_dicom=False)
    status, text = daemon.http("/metrics")
    exported = set(re.findall(r"^# TYPE (\S+) ", text, re.M))
    daemon.stop()
    if used - exported:
        lib.fail(f"alerts use metrics the daemon does not export: {sorted(used - exported)}")
    print(f"prometheus: config, rules and rule tests pass; alerts use {sorted(used)}")


def check_systemd(args, work):
    with open(os.path.join(DEPLOY, "scalestaind.service")) as f:
        unit = f.read()
    lines = {l.strip() for l in unit.splitlines()}
    missing = [m for m in UNIT_MUST_HAVE if m not in lines]
    if missing:
        lib.fail(f"deploy/scalestaind.service lacks {missing}")
    if not re.search(r"^TimeoutStopSec=\d+", unit, re.M):
        lib.fail("deploy/scalestaind.service has no TimeoutStopSec")
    if shutil.which("systemd-analyze") is None:
        lib.fail("systemd-analyze not installed (apt-get install systemd)")
    path = os.path.join(work, "scalestaind.service")
    with open(path, "w") as f:
        f.write(unit.replace("/usr/local/bin/scalestaind", args.daemon))
    r = lib.run(["systemd-analyze", "verify", path], check=False)
    complaints = [l for l in (r.stdout + r.stderr).splitlines() if "scalestaind.service" in l]
    if r.returncode != 0 or complaints:
        lib.fail(f"systemd-analyze verify exited {r.returncode}:\n{r.stdout}{r.stderr}")
    print("systemd: the unit verifies")


def check_orthanc():
    with open(os.path.join(DEPLOY, "orthanc", "orthanc.json")) as f:
        config = json.load(f)
    modality = config.get("DicomModalities", {}).get("scalestain")
    if not modality or modality.get("AET") != lib.DAEMON_AE or modality.get("Port") != 11112:
        lib.fail(f"orthanc.json: DicomModalities.scalestain is {modality}, expected AET SCALESTAIN port 11112")
    for key in ("DicomAet", "DicomPort", "HttpPort", "StorageDirectory"):
        if key not in config:
            lib.fail(f"orthanc.json lacks {key}")


def body(args, procs):
    work = lib.fresh_dir(args.work)
    check_prometheus(args, procs, work)
    check_systemd(args, work)
    check_orthanc()
    lib.run(["bash", "-n", os.path.join(DEPLOY, "demo.sh")])


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
