"""scalestaind's HTTPS (http.tls) and client certificates, end to end, with Debian's openssl and curl.

A test CA, a server certificate for 127.0.0.1, client certificates of each role and a second, untrusted CA
are made here with `openssl`. One daemon speaks HTTPS with bearer tokens and client certificates (its
tokens file maps certificate subjects to names and roles); checked with curl against the test CA:
- without credentials 401 with WWW-Authenticate (and the CORS headers for an allowed origin), /healthz and
  /readyz 200; a body above the 1 MiB limit 413;
- each role's token on /metrics, /api/v1/jobs, QIDO-RS /dicom-web/studies and STOW-RS: 200 for its role,
  403 for the others; the same with each role's client certificate (and its name in the audit lines); a
  streamed answer (WADO-RS frames, chunked) arrives whole;
- a client certificate from another CA is refused at the handshake (and counted); an unlisted one from
  the trusted CA gets 401;
- plain http:// to the HTTPS port gets a 400 in clear, is counted in scalestain_http_tls_failures_total
  {reason="plain_http"} and logged, and HTTPS answers afterwards; a request with an unknown transfer coding
  gets one 501 over HTTPS too, its body never answered; a connection that never starts its
  handshake neither delays others nor stays open past the handshake timeout (10 s);
- TLS 1.1 is refused; the bcp195 profile takes the AES profile's fallback suite AES128-SHA, bcp195-nd not;
- with require_client_certificate a client without a certificate is refused at the handshake, one with
  a valid certificate served;
- a certificate file that cannot be read stops the daemon at start with one error line naming it.
"""
import os
import re
import socket
import ssl
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

ROLES = {"ops": "monitor", "viewer": "alice", "ingest": "scanner-1"}
SUBJECT_BASE = "/O=Scalestain Test Hospital/OU=Pathology"
HANDSHAKE_TIMEOUT = 10  # HttpServerOptions::handshake_timeout
ORIGIN = "https://viewer.test"


def openssl(*args):
    lib.run(["openssl", *args])


def make_ca(folder, name):
    key, cert = os.path.join(folder, f"{name}.key"), os.path.join(folder, f"{name}.pem")
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", cert, "-days", "2",
            "-subj", f"/O=Scalestain Test/CN={name}")
    return key, cert


def issue(folder, ca, name, subject, server=False):
    """A certificate signed by `ca` (key, cert); the server's names 127.0.0.1."""
    key, csr, cert = (os.path.join(folder, f"{name}.{ext}") for ext in ("key", "csr", "pem"))
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", csr, "-subj", subject)
    ext = os.path.join(folder, f"{name}.ext")
    with open(ext, "w") as f:
        f.write("subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n" if server
                else "extendedKeyUsage=clientAuth\n")
    openssl("x509", "-req", "-in", csr, "-CA", ca[1], "-CAkey", ca[0], "-CAcreateserial", "-out", cert,
            "-days", "2", "-extfile", ext)
    return key, cert


def rfc4514(cert):
    out = lib.run(["openssl", "x509", "-noout", "-subject", "-nameopt", "RFC2253", "-in", cert]).stdout
    return out.strip().removeprefix("subject=")


class Curl:
    def __init__(self, port, ca, work):
        self.port, self.ca, self.work = port, ca, work

    def __call__(self, path, token=None, cert=None, method="GET", data=None, headers=(), scheme="https"):
        """(curl's exit code, HTTP status or 0, headers (lower-case names), body)."""
        out, hdr = os.path.join(self.work, "curl.body"), os.path.join(self.work, "curl.headers")
        for f in (out, hdr):
            if os.path.exists(f):
                os.remove(f)
        cmd = ["curl", "-sS", "--max-time", "30", "--cacert", self.ca, "-o", out, "-D", hdr, "-w", "%{http_code}",
               "-X", method]
        if token:
            cmd += ["-H", f"Authorization: Bearer {token}"]
        if cert:
            cmd += ["--key", cert[0], "--cert", cert[1]]
        for h in headers:
            cmd += ["-H", h]
        if data:
            cmd += ["--data-binary", f"@{data}"]
        r = subprocess.run(cmd + [f"{scheme}://127.0.0.1:{self.port}{path}"], capture_output=True, text=True,
                           timeout=60)
        status = int(r.stdout.strip() or 0)
        headers_out = {}
        if os.path.exists(hdr):
            for line in open(hdr, errors="replace").read().splitlines()[1:]:
                if ":" in line:
                    k, v = line.split(":", 1)
                    headers_out[k.strip().lower()] = v.strip()
        body = open(out, "rb").read() if os.path.exists(out) else b""
        return r.returncode, status, headers_out, body, r.stderr.strip()

    def expect(self, path, status, **kw):
        rc, got, headers, body, err = self(path, **kw)
        if got != status:
            who = "token" if kw.get("token") else "certificate" if kw.get("cert") else "nothing"
            lib.fail(f"{kw.get('method', 'GET')} {path} with {who} answered {got} (curl {rc}: {err}), "
                     f"expected {status}: {body[:300]!r}")
        return headers, body

    def refused_at_handshake(self, path, **kw):
        rc, got, _, body, err = self(path, **kw)
        if rc == 0 or got != 0:
            lib.fail(f"GET {path} was not refused at the TLS handshake: curl {rc}, status {got}, {body[:200]!r}")
        return err


def stow_body(files, path, boundary="tls-boundary"):
    with open(path, "wb") as out:
        for f in files:
            out.write(f"--{boundary}\r\nContent-Type: application/dicom\r\n\r\n".encode() + open(f, "rb").read()
                      + b"\r\n")
        out.write(f"--{boundary}--\r\n".encode())
    return [f'Content-Type: multipart/related; type="application/dicom"; boundary={boundary}',
            "Accept: application/dicom+json"]


def add_token(cli, path, name, role):
    return lib.run([cli, "token", "add", "--file", path, "--name", name, "--role", role]).stdout.strip()


def tls_metric(curl, token, reason):
    _, text = curl.expect("/metrics", 200, token=token)
    return lib.parse_metrics(text.decode()).get(f'scalestain_http_tls_failures_total{{reason="{reason}"}}', 0)


def s_client(port, ca, *args):
    """Whether `openssl s_client` with `args` completes a handshake with the daemon."""
    r = subprocess.run(["openssl", "s_client", "-connect", f"127.0.0.1:{port}", "-CAfile", ca, *args],
                       input="", capture_output=True, text=True, timeout=30)
    return r.returncode == 0 and "Cipher is (NONE)" not in r.stdout


def body(args, procs):
    lib.require_tools("openssl", "curl")
    work = lib.fresh_dir(args.work)
    pki = lib.fresh_dir(os.path.join(work, "pki"))
    ca = make_ca(pki, "test-ca")
    rogue_ca = make_ca(pki, "other-ca")
    server = issue(pki, ca, "server", "/O=Scalestain Test/CN=127.0.0.1", server=True)
    certs = {role: issue(pki, ca, f"client-{role}", f"{SUBJECT_BASE}/CN={name}") for role, name in ROLES.items()}
    unlisted = issue(pki, ca, "client-unlisted", f"{SUBJECT_BASE}/CN=stranger")
    rogue = issue(pki, rogue_ca, "client-rogue", f"{SUBJECT_BASE}/CN=alice")  # alice's subject, wrong CA

    tokens_file = os.path.join(work, "tokens")
    tokens = {role: add_token(args.cli, tokens_file, f"{name}-token", role) for role, name in ROLES.items()}
    for role, name in ROLES.items():
        lib.run([args.cli, "token", "add", "--file", tokens_file, "--name", name, "--role", role,
                 "--subject", rfc4514(certs[role][1])])
    if "alice viewer subject:CN=alice,OU=Pathology,O=Scalestain Test Hospital" not in open(tokens_file).read():
        lib.fail("scalestain token add --subject did not write alice's subject line:\n" + open(tokens_file).read())

    files = lib.synth(args.cli, os.path.join(work, "synth"), 500, 300, "--tile", "256", "--seed", "11")
    study = str(lib.read(files[0], pixels=False).StudyInstanceUID)
    stow_file = os.path.join(work, "stow.bin")
    stow_headers = stow_body(files, stow_file)

    audit_path = os.path.join(work, "audit.log")
    tls = [f"http.tls.certificate={server[1]}", f"http.tls.private_key={server[0]}"]
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), wait_dicom=False, settings=[
        "jobs.stable_seconds=86400", f"http.tokens_file={tokens_file}", f"audit.path={audit_path}",
        f'http.cors_origins=["{ORIGIN}"]', f"http.tls.trusted_certificates={ca[1]}", *tls])
    if "scheme=https" not in daemon.log():
        lib.fail("event=http_listening does not say scheme=https:\n" + daemon.log())
    curl = Curl(daemon.http_port, ca[1], work)

    # A connection that sends nothing: it must hold up no other client, and be closed at the timeout.
    silent = socket.create_connection(("127.0.0.1", daemon.http_port))
    silent_since = time.monotonic()

    # Probes and refusals without credentials.
    curl.expect("/healthz", 200)
    curl.expect("/readyz", 200)
    headers, _ = curl.expect("/metrics", 401)
    if headers.get("www-authenticate") != 'Bearer realm="scalestain"':
        lib.fail(f"401 without credentials: WWW-Authenticate {headers.get('www-authenticate')!r}")

    # Limits and CORS as over plain HTTP: a body above 1 MiB gets 413; a refusal to an allowed origin carries
    # the CORS headers.
    big = os.path.join(work, "big.bin")
    with open(big, "wb") as f:
        f.write(b"x" * (1024 * 1024 + 1))
    curl.expect("/api/v1/jobs", 413, token=tokens["ops"], method="POST", data=big)
    headers, _ = curl.expect("/dicom-web/studies", 401, headers=[f"Origin: {ORIGIN}"])
    if headers.get("access-control-allow-origin") != ORIGIN:
        lib.fail(f"the 401 over HTTPS to an allowed origin lacks CORS headers: {headers}")

    # Each role's token and each role's certificate, per route: 200 for the role, 403 for the others.
    routes = [("ops", "/metrics", {}), ("ops", "/api/v1/jobs", {}), ("viewer", "/dicom-web/studies", {}),
              ("ingest", "/dicom-web/studies", {"method": "POST", "data": stow_file, "headers": stow_headers})]
    for credential in ("token", "cert"):
        for role in ROLES:
            for needed, path, extra in routes:
                given = {"token": tokens[role]} if credential == "token" else {"cert": certs[role]}
                curl.expect(path, 200 if role == needed else 403, **given, **extra)
    _, answer = curl.expect("/dicom-web/studies", 200, cert=certs["viewer"])
    if study not in answer.decode():
        lib.fail("QIDO-RS over HTTPS with the viewer's certificate does not list the stowed study")
    # A streamed answer (WADO-RS frames, sent in chunks as they are read) arrives whole over TLS.
    import pydicom
    from pydicom.encaps import generate_pixel_data_frame
    ds = pydicom.dcmread(files[0])
    n = int(ds.get("NumberOfFrames", 1))
    frames = f"/dicom-web/studies/{study}/series/{ds.SeriesInstanceUID}/instances/{ds.SOPInstanceUID}/frames/1,{n},1"
    headers, answer = curl.expect(frames, 200, token=tokens["viewer"], headers=[
        'Accept: multipart/related; type="application/octet-stream"; transfer-syntax=*'])
    stored = list(generate_pixel_data_frame(ds.PixelData, n))
    boundary = headers.get("content-type", "").split("boundary=")[-1].strip('"').encode()
    parts = [p.partition(b"\r\n\r\n")[2][:-2] for p in answer.split(b"--" + boundary)[1:-1]]
    if headers.get("transfer-encoding") != "chunked" or parts != [stored[0], stored[-1], stored[0]]:
        lib.fail(f"frames 1,{n},1 over HTTPS: {headers}, {len(parts)} parts not equal to the stored frames")

    # A certificate of the trusted CA that the tokens file does not list authenticates nobody.
    headers, _ = curl.expect("/dicom-web/studies", 401, cert=unlisted)
    # A certificate from another CA (with a listed subject) is refused at the handshake.
    err = curl.refused_at_handshake("/dicom-web/studies", cert=rogue)
    print(f"a certificate from another CA: {err}")
    # A token still works next to an unlisted certificate.
    curl.expect("/dicom-web/studies", 200, cert=unlisted, token=tokens["viewer"])

    # Plain HTTP to the HTTPS port: a clean 400 in clear, counted and logged; HTTPS goes on.
    rc, status, _, answer, err = curl("/healthz", scheme="http")
    if status != 400 or b"https_required" not in answer:
        lib.fail(f"plain HTTP to the HTTPS port answered {status} (curl {rc} {err}): {answer[:200]!r}")
    curl.expect("/healthz", 200)
    lib.wait_until(lambda: daemon.logged("event=http_tls_failed", "reason=plain_http"), 5, "the plain_http log line")

    # A request refused from its header over HTTPS as over HTTP: one 501, its body (a second request) never
    # answered, the connection closed.
    answer = b""
    context = ssl.create_default_context(cafile=ca[1])
    with socket.create_connection(("127.0.0.1", daemon.http_port), timeout=10) as raw, \
            context.wrap_socket(raw, server_hostname="127.0.0.1") as tls_socket:
        tls_socket.sendall(b"POST /healthz HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: identity\r\n\r\n"
                           b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        try:
            while piece := tls_socket.recv(65536):
                answer += piece
        except socket.timeout:
            pass
    if re.findall(rb"HTTP/1\.1 (\d{3}) ", answer) != [b"501"]:
        lib.fail(f"a request with Transfer-Encoding: identity over HTTPS got {answer[:400]!r}, expected one 501")

    # Protocol floor and profile: TLS 1.1 refused; the default bcp195 takes AES128-SHA (the fallback suite).
    if s_client(daemon.http_port, ca[1], "-tls1_1", "-cipher", "DEFAULT@SECLEVEL=0"):
        lib.fail("TLS 1.1 was accepted")
    if not s_client(daemon.http_port, ca[1], "-tls1_2", "-cipher", "ECDHE-RSA-AES128-GCM-SHA256"):
        lib.fail("bcp195 refused ECDHE-RSA-AES128-GCM-SHA256 over TLS 1.2")
    if not s_client(daemon.http_port, ca[1], "-tls1_2", "-cipher", "AES128-SHA"):
        lib.fail("bcp195 refused its fallback suite AES128-SHA")
    if s_client(daemon.http_port, ca[1], "-tls1_2", "-cipher", "AES256-SHA256"):
        lib.fail("bcp195 accepted AES256-SHA256, which no BCP 195 profile lists")

    # The silent connection: closed by the server once the handshake timeout passed, and counted.
    silent.settimeout(HANDSHAKE_TIMEOUT + 10 - (time.monotonic() - silent_since))
    try:
        closed = silent.recv(1) == b""
    except (socket.timeout, ConnectionResetError) as e:
        closed = isinstance(e, ConnectionResetError)
    waited = time.monotonic() - silent_since
    if not closed or waited < HANDSHAKE_TIMEOUT - 1:
        lib.fail(f"a silent connection was {'closed after' if closed else 'still open after'} {waited:.1f} s, "
                 f"expected a close at the {HANDSHAKE_TIMEOUT} s handshake timeout")
    silent.close()

    ops = tokens["ops"]
    want = {"plain_http": 1, "handshake_timeout": 1}
    lib.wait_until(lambda: all(tls_metric(curl, ops, r) == n for r, n in want.items()), 5,
                   f"scalestain_http_tls_failures_total {want}")
    if tls_metric(curl, ops, "client_certificate") < 1:
        lib.fail("the certificate from another CA is not counted as reason=client_certificate")
    daemon_log = daemon.log(last=100000)
    for t in tokens.values():
        if t in daemon_log:
            lib.fail("the daemon's log holds a token")

    # Audit lines name the certificate's name.
    lib.wait_until(lambda: os.path.exists(audit_path), 5, "the audit file")
    audit = open(audit_path).read()
    for who, how in (("alice", "QIDO"), ("scanner-1", "STOW"), ("alice-token", "QIDO")):
        if not re.search(rf"event=audit who={re.escape(who)} how={how}\b", audit):
            lib.fail(f"no audit line who={who} how={how} in:\n{audit}")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 on SIGTERM")

    # require_client_certificate, profile bcp195-nd: no certificate, no connection; a valid one is served.
    strict = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage-strict")), wait_dicom=False,
                        settings=[f"http.tokens_file={tokens_file}", f"http.tls.trusted_certificates={ca[1]}",
                                  "http.tls.require_client_certificate=true", "http.tls.profile=bcp195-nd", *tls])
    curl = Curl(strict.http_port, ca[1], work)
    curl.refused_at_handshake("/healthz")
    curl.refused_at_handshake("/metrics", token=ops)
    curl.expect("/healthz", 200, cert=certs["viewer"])
    curl.expect("/metrics", 200, cert=certs["ops"])
    if s_client(strict.http_port, ca[1], "-tls1_2", "-cipher", "AES128-SHA", "-cert", certs["ops"][1],
                "-key", certs["ops"][0]):
        lib.fail("bcp195-nd accepted the fallback suite AES128-SHA")
    lib.wait_until(lambda: strict.logged("event=http_tls_failed", "reason=client_certificate"), 5,
                   "the client_certificate log line")
    strict.stop()

    # A certificate that cannot be read: the start fails with one error line naming the file.
    missing = os.path.join(pki, "missing.pem")
    r = subprocess.run([args.daemon, "--set", "dicom.port=0", "--set", "http.port=0", "--set",
                        f"storage.path={lib.fresh_dir(os.path.join(work, 'storage-bad'))}", "--set",
                        f"http.tls.certificate={missing}", "--set", f"http.tls.private_key={server[0]}"],
                       capture_output=True, text=True, timeout=60)
    errors = [line for line in (r.stdout + r.stderr).splitlines() if "level=error" in line]
    if r.returncode == 0 or len(errors) != 1 or missing not in errors[0]:
        lib.fail(f"a missing certificate: exit {r.returncode}, error lines {errors}\n{r.stderr}")
    print(f"a missing certificate: exit {r.returncode}: {errors[0]}")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
