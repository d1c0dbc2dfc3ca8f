"""scalestaind's HTTP bearer tokens (http.tokens_file) and its audit trail (audit.path), end to end.

Tokens are made with `scalestain token add` (the file holds only their SHA-256); one daemon with that file and
an audit file receives a synthetic slide by storescu. Checked with urllib:
- no token: 401 with WWW-Authenticate: Bearer realm="scalestain"; an unknown token: 401 with
  error="invalid_token"; the viewer token on /metrics: 403; the ops token on /metrics and the job API: 200;
- the viewer token on QIDO-RS: 200 with the study; the ingest token on STOW-RS: 200, on QIDO-RS: 403;
- /healthz, /readyz and a CORS preflight (OPTIONS, allowing Authorization) without a token; a 401 to an
  allowed origin carries the CORS headers (so a cross-origin viewer can read it);
- scalestain_http_auth_failures_total{reason} counts exactly the refusals made, and no log line holds a token;
- the audit file has a line per access with who/how/what: WADO-RS metadata (the viewer token's name, the
  study and series), STOW-RS (the ingest token's name, the stowed series), C-FIND by findscu (its calling AE,
  the study asked for), C-GET by getscu and C-MOVE by movescu (calling AE, study, series, the destination;
  the C-MOVE to a destination nobody listens at as outcome=failure with its counts),
  C-STORE by storescu; audit lines go to that file, not to the normal log;
- a daemon without http.tokens_file warns at start-up that HTTP is unauthenticated, and answers as before.
"""
import json
import os
import re
import sys
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

ORIGIN = "http://viewer.test"


def request(daemon, method, path, token=None, headers=None, data=None):
    headers = dict(headers or {})
    if token is not None:
        headers["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}{path}", data=data, method=method,
                                 headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def expect(daemon, method, path, status, token=None, headers=None, data=None):
    got, answer_headers, body = request(daemon, method, path, token, headers, data)
    if got != status:
        lib.fail(f"{method} {path} with {'no token' if token is None else 'a token'} answered {got}, expected "
                 f"{status}: {body[:300]!r}")
    return answer_headers, body


def add_token(cli, path, name, role):
    token = lib.run([cli, "token", "add", "--file", path, "--name", name, "--role", role]).stdout.strip()
    if not re.fullmatch(r"[0-9a-f]{64}", token):
        lib.fail(f"scalestain token add printed {token!r}, not a 64-digit hex token")
    return token


def logfmt(line):
    return {k: v.strip('"') for k, v in re.findall(r'(\w+)=("(?:[^"\\]|\\.)*"|\S*)', line)}


def stow_body(files, boundary="auth-boundary"):
    body = b""
    for f in files:
        with open(f, "rb") as fh:
            body += f"--{boundary}\r\nContent-Type: application/dicom\r\n\r\n".encode() + fh.read() + b"\r\n"
    return body + f"--{boundary}--\r\n".encode(), f'multipart/related; type="application/dicom"; boundary={boundary}'


def body(args, procs):
    lib.require_tools("storescu", "findscu", "getscu", "movescu")
    work = lib.fresh_dir(args.work)
    files = lib.synth(args.cli, os.path.join(work, "synth"), 600, 400, "--tile", "256", "--seed", "7")
    stowed = lib.synth(args.cli, os.path.join(work, "synth-stow"), 500, 300, "--tile", "256", "--seed", "8")
    first = lib.read(files[0], pixels=False)
    study, series = str(first.StudyInstanceUID), str(first.SeriesInstanceUID)
    stow_series = str(lib.read(stowed[0], pixels=False).SeriesInstanceUID)

    tokens_file = os.path.join(work, "tokens")
    ops = add_token(args.cli, tokens_file, "prometheus", "ops")
    viewer = add_token(args.cli, tokens_file, "alice", "viewer")
    ingest = add_token(args.cli, tokens_file, "scanner-1", "ingest")
    text = open(tokens_file).read()
    if oct(os.stat(tokens_file).st_mode & 0o777) != "0o600":
        lib.fail(f"the token file has mode {oct(os.stat(tokens_file).st_mode & 0o777)}, expected 0600")
    for t in (ops, viewer, ingest):
        if t in text:
            lib.fail("the token file holds a token in clear")
    if len(text.splitlines()) != 3 or "alice viewer sha256:" not in text:
        lib.fail(f"unexpected token file:\n{text}")

    audit_path = os.path.join(work, "audit.log")
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=[
        "jobs.stable_seconds=86400", f"http.tokens_file={tokens_file}", f"audit.path={audit_path}",
        f'http.cors_origins=["{ORIGIN}"]', "destinations.rx.ae_title=RX", "destinations.rx.host=127.0.0.1",
        f"destinations.rx.port={lib.free_port()}"])
    lib.storescu(daemon.dicom_port, files, calling_ae="E2EAUTH")

    # 401 without a token, and with an unknown one; 403 for a role that does not cover the route.
    headers, _ = expect(daemon, "GET", "/metrics", 401)
    if headers.get("WWW-Authenticate") != 'Bearer realm="scalestain"':
        lib.fail(f"401 without a token: WWW-Authenticate {headers.get('WWW-Authenticate')!r}")
    headers, _ = expect(daemon, "GET", "/metrics", 401, token="0" * 64)
    if headers.get("WWW-Authenticate") != 'Bearer realm="scalestain", error="invalid_token"':
        lib.fail(f"401 for an unknown token: WWW-Authenticate {headers.get('WWW-Authenticate')!r}")
    expect(daemon, "GET", "/metrics", 403, token=viewer)
    expect(daemon, "GET", "/api/v1/jobs", 403, token=ingest)
    headers, _ = expect(daemon, "GET", "/dicom-web/studies", 401, headers={"Origin": ORIGIN})
    # A cross-origin viewer can only read a 401 (and ask for a token) when it carries the CORS headers.
    if headers.get("Access-Control-Allow-Origin") != ORIGIN or \
            "WWW-Authenticate" not in headers.get("Access-Control-Expose-Headers", ""):
        lib.fail(f"the 401 to an allowed origin lacks CORS headers: {headers}")
    expect(daemon, "GET", "/api/v1/jobs", 200, token=ops)
    # Retrying a job changes it: the ops role only, and audited (here a job that does not exist).
    expect(daemon, "POST", "/api/v1/jobs/999/retry", 403, token=viewer)
    expect(daemon, "POST", "/api/v1/jobs/999/retry", 404, token=ops)

    # Roles on DICOMweb.
    _, answer = expect(daemon, "GET", "/dicom-web/studies", 200, token=viewer)
    if study not in answer.decode():
        lib.fail("QIDO-RS with the viewer token does not list the study sent")
    expect(daemon, "GET", "/dicom-web/studies", 403, token=ingest)
    expect(daemon, "GET", "/dicom-web/studies", 403, token=ops)
    expect(daemon, "GET", f"/dicom-web/studies/{study}/series/{series}/metadata", 200, token=viewer)
    data, content_type = stow_body(stowed)
    stow_headers = {"Content-Type": content_type, "Accept": "application/dicom+json"}
    expect(daemon, "POST", "/dicom-web/studies", 403, token=viewer, headers=stow_headers, data=data)
    expect(daemon, "POST", "/dicom-web/studies", 200, token=ingest, headers=stow_headers, data=data)

    # Open: probes and CORS preflights (a browser sends no credentials on those).
    expect(daemon, "GET", "/healthz", 200)
    expect(daemon, "GET", "/readyz", 200)
    headers, _ = expect(daemon, "OPTIONS", "/dicom-web/studies", 204, headers={
        "Origin": ORIGIN, "Access-Control-Request-Method": "GET"})
    if "authorization" not in headers.get("Access-Control-Allow-Headers", "").lower():
        lib.fail(f"the preflight does not allow Authorization: {headers}")

    # Refusals so far: missing 2 (/metrics, QIDO), invalid 1, forbidden 6 (/metrics, jobs, job retry, 2 QIDO,
    # STOW).
    _, text = expect(daemon, "GET", "/metrics", 200, token=ops)
    metrics = lib.parse_metrics(text.decode())
    for reason, want in (("missing", 2), ("invalid", 1), ("forbidden", 6)):
        got = metrics.get(f'scalestain_http_auth_failures_total{{reason="{reason}"}}')
        if got != want:
            lib.fail(f"scalestain_http_auth_failures_total{{reason={reason}}} is {got}, expected {want}")

    # C-FIND by findscu, audited with its calling AE.
    lib.findscu(daemon.dicom_port, "STUDY", {"StudyInstanceUID": study}, work)

    # C-GET into a folder and a C-MOVE to a configured destination (nobody listens there: the retrieve is
    # still audited, as the failure it is, with its counts).
    get_dir = lib.fresh_dir(os.path.join(work, "got"))
    lib.run(["getscu", "-S", *lib.prefer_option(str(first.file_meta.TransferSyntaxUID)), "-aet", "E2EGET",
             "-aec", daemon.ae_title, "-od", get_dir, "-k", "QueryRetrieveLevel=SERIES",
             "-k", f"StudyInstanceUID={study}", "-k", f"SeriesInstanceUID={series}", "127.0.0.1",
             str(daemon.dicom_port)])
    lib.run(["movescu", "-S", "-aet", "E2EMOVE", "-aec", daemon.ae_title, "-aem", "RX",
             "-k", "QueryRetrieveLevel=SERIES", "-k", f"StudyInstanceUID={study}",
             "-k", f"SeriesInstanceUID={series}", "127.0.0.1", str(daemon.dicom_port)], check=False)

    lib.wait_until(lambda: os.path.exists(audit_path) and "C-MOVE" in open(audit_path).read(), 10,
                   "the C-MOVE audit line")
    log = daemon.log(last=100000)
    for t in (ops, viewer, ingest):
        if t in log:
            lib.fail("the daemon's log holds a token")
    refused = [logfmt(line) for line in log.splitlines() if "event=http_auth_failed" in line]
    if len(refused) != 9 or not all(r.get("client") == "127.0.0.1" and r.get("path") for r in refused):
        lib.fail(f"expected 9 event=http_auth_failed lines with client and path, got {refused}")
    if "event=audit" in log:
        lib.fail("audit lines went to the normal log although audit.path is set")
    audit = [logfmt(line) for line in open(audit_path).read().splitlines()]
    print(f"{len(audit)} audit lines, e.g. {audit[:2]}")

    def audited(**want):
        if not any(all(a.get(k) == v for k, v in want.items()) for a in audit):
            lib.fail(f"no audit line with {want} among:\n" + "\n".join(map(str, audit)))

    audited(event="audit", who="alice", how="WADO", study=study, series=series, outcome="200", client="127.0.0.1")
    audited(event="audit", who="alice", how="QIDO", outcome="200")
    audited(event="audit", who="prometheus", how="JOB-RETRY", outcome="404", client="127.0.0.1")
    audited(event="audit", who="scanner-1", how="STOW", series=stow_series, outcome="stored")
    audited(event="audit", who="E2EFIND", how="C-FIND", study=study, outcome="success", client="127.0.0.1")
    # Every C-STORE line names the study and series of its instance, and where it came from.
    stores = [a for a in audit if a.get("how") == "C-STORE"]
    if len(stores) != len(files) or not all(a.get("who") == "E2EAUTH" and a.get("study") == study and
                                            a.get("series") == series and a.get("client") == "127.0.0.1" and
                                            a.get("outcome") == "stored" for a in stores):
        lib.fail(f"expected {len(files)} C-STORE audit lines with E2EAUTH, the study, series and client:\n{stores}")
    audited(event="audit", who="E2EGET", how="C-GET", study=study, series=series, outcome="success",
            detail=f"instances={len(files)}", client="127.0.0.1")
    moves = [a for a in audit if a.get("how") == "C-MOVE" and a.get("who") == "E2EMOVE" and a.get("study") == study
             and a.get("series") == series and a.get("client") == "127.0.0.1" and a.get("outcome") == "failure"
             and a.get("detail", "").startswith(f"instances={len(files)} completed=0 failed={len(files)} warning=0 "
                                                "destination=RX broken: ")]
    if len(moves) != 1:
        lib.fail("expected one C-MOVE audit line with outcome=failure, the counts and destination=RX among:\n"
                 + "\n".join(map(str, audit)))
    # Refused requests reach no data and leave no audit line: the viewer's refused STOW is not there.
    if any(a.get("how") == "STOW" and a.get("who") == "alice" for a in audit):
        lib.fail("a refused STOW-RS was audited as an access")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 on SIGTERM")

    # Without a token file: today's behaviour, with a warning at start-up.
    open_daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage-open")), wait_dicom=False)
    expect(open_daemon, "GET", "/metrics", 200)
    expect(open_daemon, "GET", "/dicom-web/studies", 200)
    if "event=http_unauthenticated" not in open_daemon.log():
        lib.fail("a daemon without http.tokens_file did not warn that HTTP is unauthenticated")
    open_daemon.stop()


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
