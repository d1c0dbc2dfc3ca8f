"""The files of deploy/ checked with the tools that consume them.

- scalestaind.toml against the daemon's configuration schema (`scalestaind --print-schema`): it loads; it
  states every key of a fixed table, with the schema's default as its value (but for a default of the build,
  the viewer folder); it has no key the schema does not know; and every key of a named table or array entry
  (destinations.NAME, processing.rules) appears in an example entry, as a key or a commented `# key = ...`
  line (a commented `# [[processing.rules]]` header starts an example entry too).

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
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

DEPLOY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "deploy")
UNIT_MUST_HAVE = ["User=scalestain", "StateDirectory=scalestain", "ProtectSystem=strict", "ProtectHome=yes",
                  "PrivateTmp=yes", "NoNewPrivileges=yes", "CapabilityBoundingSet=", "Restart=on-failure",
                  "KillSignal=SIGTERM", "ReadWritePaths=/var/lib/scalestain",
                  "ExecStart=/usr/local/bin/scalestaind --config /etc/scalestain/scalestaind.toml"]


HEADER = re.compile(r"^#?\s*\[\[?\s*([A-Za-z0-9_.-]+)\s*\]\]?\s*$")
COMMENTED_KEY = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*=")


def check_config_file(args):
    path = os.path.join(DEPLOY, "scalestaind.toml")
    schema = {}
    for line in lib.run([args.daemon, "--print-schema"]).stdout.splitlines():
        if not line.startswith("#"):
            key, kind, default, _allowed, _description = line.split("\t")
            schema[key] = (kind, default)
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    problems = []
    found = set()  # schema keys the file gives, as keys or, in entries, commented examples

    def kind_of(pat):
        return schema.get(pat, ("table",))[0]  # an entry (destinations.NAME) is a table

    def entries(kind, where, value):
        """The tables under a key of this kind, each with its place: one, one per name or one per item."""
        if kind == "table":
            return [(where, value)]
        if kind == "tables by name":
            return [(f"{where}.{name}", entry) for name, entry in value.items()]
        if kind == "array of tables":
            return [(f"{where}[{i}]", entry) for i, entry in enumerate(value)]
        return []

    def entry_pattern(pat):
        return pat + {"tables by name": ".NAME", "array of tables": "[]"}.get(kind_of(pat), "")

    def walk(value, where, pat):
        if pat and pat not in schema:
            problems.append(f"{where}: a key the schema does not know")
            return
        found.add(pat)
        for entry_where, entry in entries(kind_of(pat), where, value):
            base = entry_pattern(pat)
            for k, v in entry.items():
                walk(v, f"{entry_where}.{k}" if entry_where else k, f"{base}.{k}" if base else k)

    walk(doc, "", "")
    # Commented examples in the entries of named tables and arrays: "# tls = true".
    region = ""
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if m := HEADER.match(line.strip()):
                region = ""
                for part in m.group(1).split("."):
                    region = entry_pattern(region) if kind_of(region) == "tables by name" else (
                        f"{region}.{part}" if region else part)
                region = entry_pattern(region) if kind_of(region) == "array of tables" else region
                # A commented example entry ("# [destinations.pacs]") states its table's key.
                found.add(region.removesuffix(".NAME").removesuffix("[]"))
            elif (m := COMMENTED_KEY.match(line.strip())) and ("NAME" in region or "[]" in region):
                key = f"{region}.{m.group(1)}"
                if key not in schema:
                    problems.append(f"line {number}: example key {key} the schema does not know")
                found.add(key)
    for key, (kind, default) in schema.items():
        if key not in found:
            problems.append(f"{key}: missing" + (f" (schema default {default})" if default else ""))
            continue
        if "NAME" in key or "[]" in key or not default or default.endswith(" (this build's)"):
            continue
        value = doc
        for part in key.split("."):
            value = value[part]
        if value != tomllib.loads("v = " + default)["v"]:
            problems.append(f"{key} = {value!r}, but the schema's default is {default}")
    if problems:
        lib.fail("deploy/scalestaind.toml disagrees with scalestaind --print-schema:\n  " + "\n  ".join(problems))
    lib.run([args.daemon, "--config", path, "--print-config"])  # the daemon reads it: values valid together
    print(f"scalestaind.toml: states all {len(schema)} schema keys, defaults as the schema's")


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
    check_config_file(args)
    check_prometheus(args, procs, work)
    check_systemd(args, work)
    check_orthanc()
    lib.run(["bash", "-n", os.path.join(DEPLOY, "demo.sh")])


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
