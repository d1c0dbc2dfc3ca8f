"""The Debian package CPack builds (deploy/cmake/packaging.cmake), checked with dpkg-deb and lintian; never
installed on this machine.

- Built afresh into the test's folder by `cpack -G DEB` on the build tree (the programs are already built,
  so CPack only installs and packs them), bounded by a timeout.
- dpkg-deb -I: package scalestain, a Depends that names the shared libraries (from dpkg-shlibdeps) and
  adduser, the maintainer scripts postinst, prerm and postrm (postinst creates the account and the state
  folder and enables the unit without starting it), conffiles listing /etc/scalestain/scalestaind.toml.
- dpkg-deb -c: the programs in /usr/bin, the unit in /lib/systemd/system, the configuration in /etc, the
  viewer, the Prometheus rules and the docs under /usr/share; the packed unit runs /usr/bin/scalestaind.
- lintian: no error, and no warning but those deploy/cmake/packaging.cmake explains.
"""
import glob
import os
import re
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import install_testlib  # noqa: E402

CPACK_TIMEOUT = 300
CONFFILE = "/etc/scalestain/scalestaind.toml"
EXPECTED = ["./usr/bin/scalestain", "./usr/bin/scalestaind", "./lib/systemd/system/scalestaind.service",
            "." + CONFFILE, "./usr/share/scalestain/viewer/index.html",
            "./usr/share/scalestain/prometheus/scalestain-alerts.yml",
            "./usr/share/scalestain/prometheus/scalestain-scrape.yml", "./usr/share/doc/scalestain/README.md",
            "./usr/share/doc/scalestain/docs/conformance-statement.md", "./usr/share/doc/scalestain/copyright",
            "./usr/share/doc/scalestain/changelog.Debian.gz",
            "./usr/share/doc/scalestain/changelog.gz"]
# The warnings deploy/cmake/packaging.cmake explains (no man pages; not an upload to Debian's archive).
ACCEPTED_WARNINGS = {"no-manual-page", "initial-upload-closes-no-bugs"}


def build_package(build, work):
    out = lib.fresh_dir(os.path.join(work, "package"))
    lib.run(["cpack", "-G", "DEB", "--config", os.path.join(build, "CPackConfig.cmake"), "-B", out],
            timeout=CPACK_TIMEOUT, cwd=build)
    debs = glob.glob(os.path.join(out, "scalestain_*.deb"))
    lib.check(len(debs) == 1, f"cpack made {debs} in {out}, not one scalestain_*.deb")
    return debs[0]


def check_control(deb, work):
    info = lib.run(["dpkg-deb", "-I", deb]).stdout
    for member in ("postinst", "prerm", "postrm", "conffiles"):
        lib.check(re.search(rf"\s{member}\s", info), f"the package has no {member}:\n{info}")
    fields = {f: lib.run(["dpkg-deb", "-f", deb, f]).stdout.strip() for f in ("Package", "Depends", "Version")}
    lib.check(fields["Package"] == "scalestain", f"package name {fields['Package']!r}")
    depends = [d.strip() for d in fields["Depends"].split(",") if d.strip()]
    lib.check(any(d.startswith("libdcmtk") for d in depends) and any(d.startswith("libc6") for d in depends),
              f"Depends lacks the shared libraries dpkg-shlibdeps finds: {fields['Depends']!r}")
    lib.check("adduser" in depends, f"Depends lacks adduser (the postinst's): {fields['Depends']!r}")
    control = lib.fresh_dir(os.path.join(work, "control"))
    lib.run(["dpkg-deb", "-e", deb, control])
    with open(os.path.join(control, "conffiles")) as f:
        lib.check(f.read().split() == [CONFFILE], f"conffiles does not list exactly {CONFFILE}")
    with open(os.path.join(control, "postinst")) as f:
        postinst = f.read()
    for must in ("adduser --system", "/var/lib/scalestain", "deb-systemd-helper enable"):
        lib.check(must in postinst, f"postinst lacks {must!r}")
    lib.check(not re.search(r"\b(start|restart)\s+\"?\$unit", postinst.replace("try-restart", "")),
              "postinst starts the daemon on a first install")
    for script in ("postinst", "prerm", "postrm"):
        path = os.path.join(control, script)
        lib.check(os.access(path, os.X_OK), f"{script} is not executable")
        lib.run(["sh", "-n", path])
    print(f"control: {fields['Package']} {fields['Version']}, Depends {len(depends)} packages, "
          "maintainer scripts and conffiles present")


def check_contents(deb, work):
    listing = lib.run(["dpkg-deb", "-c", deb]).stdout
    paths = {line.split()[-1] for line in listing.splitlines() if line.strip()}
    missing = [p for p in EXPECTED if p not in paths]
    lib.check(not missing, f"the package lacks {missing}")
    lib.check(not any(p.startswith("./usr/local") for p in paths), "the package has files under /usr/local")
    tree = lib.fresh_dir(os.path.join(work, "tree"))
    lib.run(["dpkg-deb", "-x", deb, tree])
    unit = install_testlib.read(os.path.join(tree, "lib/systemd/system/scalestaind.service"))
    lib.check("ExecStart=/usr/bin/scalestaind --config /etc/scalestain/scalestaind.toml" in unit.splitlines(),
              "the packed unit does not run /usr/bin/scalestaind")
    print(f"contents: {len(paths)} entries, every expected path present")


def check_lintian(deb):
    if shutil.which("lintian") is None:
        lib.fail("lintian not installed (apt-get install lintian; deploy/install-deps.sh)")
    r = lib.run(["lintian", "--tag-display-limit", "0", deb], check=False, timeout=300)
    tags = re.findall(r"^([EW]): \S+: (\S+)", r.stdout, re.M)
    unexplained = [f"{level}: {tag}" for level, tag in tags if level == "E" or tag not in ACCEPTED_WARNINGS]
    lib.check(not unexplained, f"lintian reports {unexplained}:\n{r.stdout}{r.stderr}")
    print(f"lintian: no error, warnings only {sorted({t for _, t in tags})}")


def body(args, procs):
    work = lib.fresh_dir(args.work)
    lib.require_tools("dpkg-deb", "cpack")
    deb = build_package(install_testlib.build_dir(args), work)
    check_control(deb, work)
    check_contents(deb, work)
    check_lintian(deb)


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
