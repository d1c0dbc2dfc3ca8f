"""scalestaind believes X-Forwarded-* only from http.trusted_proxies, and builds URLs from http.public_url.

Three daemons on loopback receive a small synthetic slide by STOW-RS, each request carrying
X-Forwarded-For: 203.0.113.66 and X-Forwarded-Proto: https. Checked:
- no trusted proxy (the default): the STOW audit lines and the instance_stored log lines name 127.0.0.1,
  the peer, and 203.0.113.66 appears nowhere; the RetrieveURL is http://127.0.0.1:PORT/dicom-web/... (the
  connection's own scheme and its Host), not https;
- http.trusted_proxies=["127.0.0.1"]: the audit names 203.0.113.66 and the RetrieveURL uses https;
- http.public_url=https://pacs.example.org/scalestain: every QIDO-RS RetrieveURL starts with it, whatever
  the forwarded headers say.
"""
import json
import os
import sys
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
from test_http_auth import logfmt, stow_body  # noqa: E402

SPOOFED = "203.0.113.66"
PUBLIC = "https://pacs.example.org/scalestain"
SLIDE = []  # the DICOM files of the synthetic slide every part sends


def request(daemon, method, path, headers, data=None):
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}{path}", data=data, method=method,
                                 headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        lib.fail(f"{method} {path}: {e.code} {e.read()[:500]!r}")


def stow(daemon, files):
    data, content_type = stow_body(files)
    status, answer = request(daemon, "POST", "/dicom-web/studies", {
        "Content-Type": content_type, "Accept": "application/dicom+json",
        "X-Forwarded-For": SPOOFED, "X-Forwarded-Proto": "https", "X-Forwarded-Host": "evil.example"}, data)
    if status != 200:
        lib.fail(f"STOW-RS answered {status}: {answer}")
    return answer


def start(args, procs, work, name, *settings):
    audit_path = os.path.join(work, f"{name}-audit.log")
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, name)), settings=[
        "jobs.stable_seconds=86400", f"audit.path={audit_path}", *settings])
    return daemon, audit_path


def audit_lines(path, how):
    lib.wait_until(lambda: os.path.exists(path) and f"how={how}" in open(path).read(), 10, f"a {how} audit line")
    return [logfmt(line) for line in open(path).read().splitlines() if f"how={how}" in line]


def part_a_untrusted_peer(args, procs, work):
    files = SLIDE
    daemon, audit_path = start(args, procs, work, "untrusted")
    answer = stow(daemon, files)
    url = answer["00081190"]["Value"][0]
    want = f"http://127.0.0.1:{daemon.http_port}/dicom-web/studies/"
    if not url.startswith(want):
        lib.fail(f"the STOW RetrieveURL is {url!r}; expected it to start with {want!r} (own scheme, Host)")
    stows = audit_lines(audit_path, "STOW")
    if len(stows) != len(files) or not all(a.get("client") == "127.0.0.1" for a in stows):
        lib.fail(f"expected {len(files)} STOW audit lines with client=127.0.0.1, got {stows}")
    stored = [logfmt(line) for line in daemon.lines if "event=instance_stored" in line]
    if len(stored) != len(files) or not all(s.get("peer") == "127.0.0.1" for s in stored):
        lib.fail(f"expected {len(files)} instance_stored lines with peer=127.0.0.1, got {stored}")
    if SPOOFED in daemon.log(last=100000) or SPOOFED in open(audit_path).read():
        lib.fail(f"an untrusted peer's X-Forwarded-For ({SPOOFED}) reached the log or the audit")
    print(f"untrusted peer: RetrieveURL {url}, {len(stows)} STOW audit lines with client=127.0.0.1")
    daemon.stop()


def part_b_trusted_proxy(args, procs, work):
    files = SLIDE
    daemon, audit_path = start(args, procs, work, "trusted", 'http.trusted_proxies=["127.0.0.1"]')
    answer = stow(daemon, files)
    url = answer["00081190"]["Value"][0]
    if not url.startswith("https://evil.example/dicom-web/studies/"):
        lib.fail(f"behind a trusted proxy the RetrieveURL is {url!r}, expected https and the forwarded host")
    stows = audit_lines(audit_path, "STOW")
    if not stows or not all(a.get("client") == SPOOFED for a in stows):
        lib.fail(f"a trusted proxy's X-Forwarded-For is not the audited client: {stows}")
    print(f"trusted proxy: RetrieveURL {url}, audited client {stows[0].get('client')}")
    daemon.stop()


def part_c_public_url(args, procs, work):
    files = SLIDE
    daemon, _ = start(args, procs, work, "public", f"http.public_url={PUBLIC}/",
                      'http.trusted_proxies=["127.0.0.1"]')
    stow(daemon, files)
    _, studies = request(daemon, "GET", "/dicom-web/studies", {"X-Forwarded-Proto": "http",
                                                               "X-Forwarded-Host": "evil.example"})
    _, instances = request(daemon, "GET", "/dicom-web/instances", {})
    urls = [s["00081190"]["Value"][0] for s in studies + instances]
    if not urls or not all(u.startswith(PUBLIC + "/dicom-web/studies/") for u in urls):
        lib.fail(f"QIDO-RS RetrieveURLs do not start with http.public_url {PUBLIC}: {urls}")
    print(f"public_url: {len(urls)} QIDO-RS RetrieveURLs, e.g. {urls[0]}")
    daemon.stop()


def body(args, procs):
    work = lib.fresh_dir(args.work)
    SLIDE[:] = lib.synth(args.cli, os.path.join(work, "synth"), 300, 200, "--tile", "256", "--seed", "11")
    lib.run_parts(args, [part_a_untrusted_peer, part_b_trusted_proxy, part_c_public_url], work)


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
