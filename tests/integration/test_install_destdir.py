"""`cmake --install build --prefix /usr` into a DESTDIR, and the daemon run from what it installed.

- The files land where a Debian system has them: /usr/bin/scalestain and scalestaind, the viewer bundle in
  /usr/share/scalestain/viewer, the Prometheus rules in /usr/share/scalestain/prometheus, README.md and docs/
  in /usr/share/doc/scalestain, the unit in /lib/systemd/system, the configuration in /etc/scalestain.
- The installed unit runs the installed binary (ExecStart=/usr/bin/scalestaind --config
  /etc/scalestain/scalestaind.toml) and passes `systemd-analyze verify`; the installed configuration's
  http.viewer_directory is the installed viewer folder. With --prefix /opt/scalestain both follow the prefix.
- The installed scalestaind, started with the installed configuration (storage, ports and the viewer folder,
  which sits under DESTDIR here, overridden by --set), answers /healthz and serves the installed index.html
  at /viewer/.
"""
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import install_testlib  # noqa: E402

EXEC_START = "ExecStart={prefix}/bin/scalestaind --config /etc/scalestain/scalestaind.toml"
VIEWER_KEY = 'viewer_directory = "{prefix}/share/scalestain/viewer"'


def install(build, destdir, prefix):
    lib.fresh_dir(destdir)
    r = subprocess.run(["cmake", "--install", build, "--prefix", prefix], capture_output=True, text=True,
                       timeout=lib.TOOL_TIMEOUT, env=dict(os.environ, DESTDIR=destdir))
    if r.returncode != 0:
        lib.fail(f"cmake --install --prefix {prefix} exited {r.returncode}:\n{r.stdout}{r.stderr}")


def check_layout(destdir, prefix, unit_dir):
    root = destdir + prefix
    for program in ("scalestain", "scalestaind"):
        lib.check(os.access(os.path.join(root, "bin", program), os.X_OK), f"{prefix}/bin/{program} not installed")
    for path in ("share/scalestain/viewer/index.html", "share/scalestain/prometheus/scalestain-alerts.yml",
                 "share/scalestain/prometheus/scalestain-scrape.yml", "share/doc/scalestain/README.md",
                 "share/doc/scalestain/docs/conformance-statement.md", "share/doc/scalestain/copyright"):
        lib.check(os.path.isfile(os.path.join(root, path)), f"{prefix}/{path} not installed")
    unit = install_testlib.read(os.path.join(destdir + unit_dir, "scalestaind.service"))
    lines = {line.strip() for line in unit.splitlines()}
    lib.check(EXEC_START.format(prefix=prefix) in lines,
              f"the installed unit does not run {prefix}/bin/scalestaind:\n{unit}")
    lib.check("/usr/local" not in unit or prefix == "/usr/local", "the installed unit still names /usr/local")
    config = install_testlib.read(os.path.join(destdir, "etc/scalestain/scalestaind.toml"))
    lib.check(VIEWER_KEY.format(prefix=prefix) in config.splitlines(),
              f"the installed configuration's viewer_directory is not {prefix}/share/scalestain/viewer")
    print(f"--prefix {prefix}: files in place, unit and configuration name {prefix}")
    return unit


def verify_unit(unit, destdir, work):
    """systemd-analyze verify, with ExecStart pointed at the binary under DESTDIR (/usr/bin has none)."""
    if shutil.which("systemd-analyze") is None:
        lib.fail("systemd-analyze not installed (apt-get install systemd)")
    path = os.path.join(work, "scalestaind.service")
    with open(path, "w") as f:
        f.write(unit.replace("/usr/bin/scalestaind", destdir + "/usr/bin/scalestaind"))
    r = lib.run(["systemd-analyze", "verify", path], check=False)
    complaints = [line for line in (r.stdout + r.stderr).splitlines() if "scalestaind.service" in line]
    if r.returncode != 0 or complaints:
        lib.fail(f"systemd-analyze verify of the installed unit exited {r.returncode}:\n{r.stdout}{r.stderr}")
    print("the installed unit verifies")


def run_installed(args, procs, destdir, work):
    config = os.path.join(destdir, "etc/scalestain/scalestaind.toml")
    viewer = os.path.join(destdir, "usr/share/scalestain/viewer")
    installed = type(args)(**vars(args))
    installed.daemon = os.path.join(destdir, "usr/bin/scalestaind")
    # Daemon builds its command with daemon_command; this run adds the installed configuration to it (its
    # --set overrides apply on top of the file, wherever --config stands).
    base_command = lib.daemon_command
    lib.daemon_command = lambda *a, **k: base_command(*a, **k) + ["--config", config]
    try:
        daemon = lib.Daemon(installed, procs, lib.fresh_dir(os.path.join(work, "storage")),
                            settings=[f"http.viewer_directory={viewer}"])
    finally:
        lib.daemon_command = base_command
    lib.check(daemon.cmd[0] == installed.daemon and config in daemon.cmd, f"not the installed daemon: {daemon.cmd}")
    status, body = daemon.http("/healthz")
    lib.check(status == 200, f"/healthz of the installed daemon: {status} {body}")
    status, content_type, body = daemon.http_response("/viewer/")
    with open(os.path.join(viewer, "index.html")) as f:
        index = f.read()
    lib.check(status == 200 and body == index,
              f"/viewer/ of the installed daemon: {status} {content_type}, not the installed index.html")
    lib.check(daemon.stop() == 0, "the installed daemon did not exit 0 on SIGTERM")
    print("the installed daemon answers /healthz and serves the installed viewer at /viewer/")


def body(args, procs):
    work = lib.fresh_dir(args.work)
    build = install_testlib.build_dir(args)
    destdir = os.path.join(work, "destdir")
    install(build, destdir, "/usr")
    unit = check_layout(destdir, "/usr", "/lib/systemd/system")
    verify_unit(unit, destdir, work)
    run_installed(args, procs, destdir, work)
    other = os.path.join(work, "destdir-opt")
    install(build, other, "/opt/scalestain")
    check_layout(other, "/opt/scalestain", "/opt/scalestain/lib/systemd/system")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
