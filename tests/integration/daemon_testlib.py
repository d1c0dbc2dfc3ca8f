"""Helpers of the scalestaind end-to-end tests: starting real processes (the daemon, DCMTK's storescp,
Orthanc) on free loopback ports, talking to them with DCMTK's command-line tools and HTTP, and reading what
they stored with pydicom. Nothing here shares code with the daemon: the checks go through its public
interfaces (DICOM, HTTP, the files and the SQLite index it documents in service/store/instance_store.hpp).

Every test runs under Debian's /usr/bin/python3 with ctest's arguments (--cli --data --shared --work) and
exits 0 (pass) or 1 (fail): a missing tool fails the test, as it would otherwise pass without running. Every
process a test starts is registered in a Processes object that kills it in the test's finally block; every
wait is bounded. The generic helpers (arguments, folders, DICOM files) come from the script tests' library,
tests/scripts/scalestain_testlib.py.
"""
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts"))
import scalestain_testlib  # noqa: E402
from scalestain_testlib import WSI_SOP_CLASS, dicom_files, fresh_dir  # noqa: E402,F401

START_TIMEOUT = 30
STOP_TIMEOUT = 30
TOOL_TIMEOUT = 120
DAEMON_AE = "SCALESTAIN"

# storescu option that proposes a file's own transfer syntax (plus the uncompressed ones), by syntax UID;
# uncompressed files need none.
PROPOSE_OPTION = {
    "1.2.840.10008.1.2.4.50": "-xy",   # JPEG baseline
    "1.2.840.10008.1.2.4.90": "-xv",   # JPEG 2000 lossless
    "1.2.840.10008.1.2.4.91": "-xw",   # JPEG 2000
    "1.2.840.10008.1.2.4.80": "-xt",   # JPEG-LS lossless
    "1.2.840.10008.1.2.4.81": "-xu",   # JPEG-LS near-lossless
    "1.2.840.10008.1.2.5": "-xr",      # RLE
}


# getscu option that prefers a syntax for the storage contexts it offers the daemon.
def prefer_option(syntax):
    option = PROPOSE_OPTION.get(syntax)
    return ["+" + option[1:]] if option else []


class TestFailed(Exception):
    pass


def fail(message):
    """Fails the test (run_test reports it after killing the test's processes)."""
    raise TestFailed(message)


def check(ok, message):
    if not ok:
        fail(message)


def parse_args():
    """ctest's arguments, with args.daemon: scalestaind, built beside the CLI (the test fails when either is
    missing)."""
    args = scalestain_testlib.parse_args()
    args.cli = os.path.abspath(args.cli)
    args.daemon = os.path.join(os.path.dirname(args.cli), "scalestaind")
    if not os.access(args.daemon, os.X_OK):
        scalestain_testlib.fail(f"the daemon {args.daemon} was not built")
    return args


def require_tools(*names):
    missing = [n for n in names if shutil.which(n) is None]
    if missing:
        fail(f"{', '.join(missing)} not installed (Debian packages dcmtk, dicom3tools; deploy/install-deps.sh)")
    try:
        import pydicom  # noqa: F401
    except ImportError:
        fail("pydicom missing: install python3-pydicom and run with /usr/bin/python3")


def run_test(body, args):
    """Runs body(args, procs) and exits with ctest's code; every process in procs is killed afterwards."""
    procs = Processes()
    code = 0
    try:
        body(args, procs)
        print("all checks passed")
    except TestFailed as e:
        print(f"FAIL: {e}")
        code = 1
    finally:
        procs.kill_all()
    sys.exit(code)


def run_parts(args, parts, work):
    """Runs each part(args, procs, work) of a test with its own Processes (killed after it), all of them even
    when one fails, then fails naming the parts that failed. SCALESTAIN_FAULT_PARTS=a,c runs only the parts
    whose name is part_a_..., part_c_... (while working on them)."""
    only = os.environ.get("SCALESTAIN_FAULT_PARTS")
    failures = []
    for part in parts:
        if only and part.__name__[5] not in only.split(","):
            continue
        part_procs = Processes()
        try:
            part(args, part_procs, work)
        except TestFailed as e:
            print(f"FAIL: {part.__name__}: {e}")
            failures.append(part.__name__)
        finally:
            part_procs.kill_all()
    if failures:
        fail(f"{len(failures)} part(s) failed: {', '.join(failures)}")


def free_port():
    """A TCP port nobody listens on now (the kernel's choice for an ephemeral bind on loopback)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout, what, interval=0.2, log=None):
    """Polls predicate() until it returns something truthy (returned) or fails naming `what` (and showing
    log.log(), the output of a LoggedProcess, when given)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            fail(f"timed out after {timeout} s waiting for {what}" + (f"; log:\n{log.log()}" if log else ""))
        time.sleep(interval)


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def run(cmd, timeout=TOOL_TIMEOUT, check=True, cwd=None):
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired:
        fail(f"{' '.join(cmd)} did not finish within {timeout} s")
    if check and r.returncode != 0:
        fail(f"{' '.join(cmd)} exited {r.returncode}:\n{r.stdout}{r.stderr}")
    return r


# --- processes ---------------------------------------------------------------------------------------------

class Processes:
    """The processes a test started, killed (SIGKILL, by their own pid) when the test ends."""

    def __init__(self):
        self.items = []

    def add(self, proc):
        self.items.append(proc)
        return proc

    def kill_all(self):
        for p in self.items:
            if p.poll() is None:
                p.kill()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    pass


class LoggedProcess:
    """A process whose stderr and stdout lines are collected by a reader thread (so its pipe never fills)."""

    def __init__(self, procs, cmd, on_line=None, cwd=None, preexec_fn=None):
        self.cmd = cmd
        self.lines = []
        self._on_line = on_line
        self.proc = procs.add(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                               cwd=cwd, errors="replace", preexec_fn=preexec_fn))
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            if self._on_line:
                self._on_line(line)
        if self._on_line:
            self._on_line(None)

    def alive(self):
        return self.proc.poll() is None

    def log(self, last=80):
        return "\n".join(self.lines[-last:])

    def events(self):
        """The event names of the logfmt lines so far, in order."""
        return [m.group(1) for m in (re.search(r"\bevent=(\S+)", line) for line in list(self.lines)) if m]

    def logged(self, *parts):
        """Whether one line holds every one of `parts`."""
        return any(all(p in line for p in parts) for line in list(self.lines))

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=STOP_TIMEOUT)
        self._reader.join(timeout=5)


# --- the daemon ----------------------------------------------------------------------------------------------

def daemon_command(args, storage, dicom_port, settings=(), ae_title=DAEMON_AE):
    """The scalestaind command line of Daemon: a DICOM port, an ephemeral HTTP port, `storage`, `settings`."""
    cmd = [args.daemon,
           "--set", f"dicom.port={dicom_port}", "--set", f"dicom.ae_title={ae_title}",
           "--set", "http.port=0", "--set", f"storage.path={storage}", "--set", "storage.min_free_bytes=0"]
    for s in settings:
        cmd += ["--set", s]
    return cmd


class Daemon(LoggedProcess):
    """scalestaind on a free DICOM port and an ephemeral HTTP port (read back from event=http_listening),
    storing under `storage`. `settings` are extra --set KEY=VALUE overrides. Returns once HTTP is up and,
    with wait_dicom, a C-ECHO succeeds (with echoscu's `echo_options`: +tls ... for a TLS port). `preexec_fn`
    runs in the child before the daemon starts (signal dispositions, limits)."""

    def __init__(self, args, procs, storage, settings=(), dicom_port=None, ae_title=DAEMON_AE, wait_dicom=True,
                 echo_options=(), preexec_fn=None):
        self.storage = storage
        self.ae_title = ae_title
        self.echo_options = list(echo_options)
        self.dicom_port = dicom_port or free_port()
        self.http_port = None
        self._listening = threading.Event()
        cmd = daemon_command(args, storage, self.dicom_port, settings, ae_title)
        super().__init__(procs, cmd, on_line=self._watch, preexec_fn=preexec_fn)
        if not self._listening.wait(START_TIMEOUT) or self.http_port is None:
            fail("scalestaind logged no event=http_listening; log:\n" + self.log())
        if wait_dicom:
            wait_until(self._echo_ok, START_TIMEOUT, f"C-ECHO to scalestaind on port {self.dicom_port}",
                       interval=0.3)

    def _watch(self, line):
        if line is None:
            self._listening.set()
            return
        m = re.search(r'\bevent"?[=:]"?http_listening\b.*\bport"?[=:](\d+)', line)
        if m:
            self.http_port = int(m.group(1))
            self._listening.set()

    def _echo_ok(self):
        if not self.alive():
            fail(f"scalestaind exited {self.proc.returncode}; log:\n" + self.log())
        r = subprocess.run(["echoscu", *self.echo_options, "-aec", self.ae_title, "127.0.0.1", str(self.dicom_port)],
                           capture_output=True, timeout=30)
        return r.returncode == 0

    def stop(self):
        """SIGTERM and the exit code (fails after STOP_TIMEOUT)."""
        self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            fail(f"scalestaind did not stop within {STOP_TIMEOUT} s of SIGTERM; log:\n" + self.log())
        self._reader.join(timeout=5)
        return code

    # HTTP
    def http_response(self, path, timeout=10):
        """GET path: (status, Content-Type, body)."""
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{self.http_port}{path}", timeout=timeout) as r:
                return r.status, r.headers.get("Content-Type"), r.read().decode()
        except urllib.error.HTTPError as e:
            return e.code, e.headers.get("Content-Type"), e.read().decode()
        except (urllib.error.URLError, ConnectionError) as e:
            fail(f"GET {path} from scalestaind failed: {e}; log:\n" + self.log())

    def http(self, path, timeout=10):
        """GET path: (status, body)."""
        status, _, body = self.http_response(path, timeout)
        return status, body

    def jobs(self):
        """The job list of GET /api/v1/jobs, each job a dict with at least id, state and series."""
        status, body = self.http("/api/v1/jobs")
        if status != 200:
            fail(f"GET /api/v1/jobs answered {status}: {body}")
        data = json.loads(body)
        jobs = data.get("jobs", data) if isinstance(data, dict) else data
        if not isinstance(jobs, list):
            fail(f"GET /api/v1/jobs is not a list of jobs: {body}")
        return [normalise_job(j) for j in jobs]

    def job(self, job_id):
        status, body = self.http(f"/api/v1/jobs/{job_id}")
        if status != 200:
            fail(f"GET /api/v1/jobs/{job_id} answered {status}: {body}")
        data = json.loads(body)
        return normalise_job(data.get("job", data))

    def wait_jobs_finished(self, series_uids, timeout, states=("done",)):
        """Waits until the newest job of every series in series_uids is done (or failed/skipped, which fail
        the test unless listed in states); returns {series uid: job}."""
        terminal = ("done", "failed", "skipped")

        def finished():
            if not self.alive():
                fail(f"scalestaind exited {self.proc.returncode}; log:\n" + self.log())
            newest = {}
            for j in self.jobs():
                if j["series"] in series_uids and (j["series"] not in newest or j["id"] > newest[j["series"]]["id"]):
                    newest[j["series"]] = j
            if len(newest) == len(series_uids) and all(j["state"] in terminal for j in newest.values()):
                return newest
            return None

        result = wait_until(finished, timeout, f"the jobs of {len(series_uids)} series to finish", interval=0.5)
        for uid, j in result.items():
            if j["state"] not in states:
                fail(f"the job of series {uid} ended {j['state']} ({j['error']}), expected {'/'.join(states)}; "
                     "log:\n" + self.log())
        return result

    def metrics(self):
        status, body = self.http("/metrics")
        if status != 200:
            fail(f"GET /metrics answered {status}")
        return parse_metrics(body)

    def index(self):
        """A read-only connection to the store's index (SQLite in WAL mode allows it next to the daemon)."""
        db = sqlite3.connect(f"file:{os.path.join(self.storage, 'index.sqlite')}?mode=ro", uri=True, timeout=10)
        db.row_factory = sqlite3.Row
        return db


# --- PostgreSQL ------------------------------------------------------------------------------------------------

PG_BIN = "/usr/lib/postgresql/15/bin"


class PostgresServer:
    """Debian's PostgreSQL 15 in a fresh folder under /tmp (short enough for a unix socket path), run as the
    `postgres` user (tests run as root) and listening only on a unix socket in that folder, so the port
    number cannot collide with another server. A server that cannot start fails the test; stop() ends it and
    removes the folder (call it in a finally: pg_ctl's server is not one of the test's processes)."""

    def __init__(self):
        import pwd
        import tempfile
        self.folder = tempfile.mkdtemp(prefix="scalestain-pg-")
        user = pwd.getpwnam("postgres")
        os.chown(self.folder, user.pw_uid, user.pw_gid)
        self.data = os.path.join(self.folder, "data")
        self.port = 5432
        self._as_postgres([f"{PG_BIN}/initdb", "-D", self.data, "-A", "trust", "-U", "postgres", "-E", "UTF8",
                           "--locale=C", "--no-sync"])
        self.start()

    def _as_postgres(self, cmd, check=True):
        return run(["runuser", "-u", "postgres", "--", *cmd], check=check)

    def start(self):
        self._as_postgres([f"{PG_BIN}/pg_ctl", "-D", self.data, "-l", os.path.join(self.folder, "server.log"), "-w",
                           "-t", "60", "-o", f"-k {self.folder} -p {self.port} -c listen_addresses='' -c fsync=off",
                           "start"])

    def stop(self, remove=True):
        self._as_postgres([f"{PG_BIN}/pg_ctl", "-D", self.data, "-m", "fast", "-w", "stop"], check=False)
        if remove:
            shutil.rmtree(self.folder, ignore_errors=True)

    def url(self, database):
        """The daemon's database.url of `database` on this server."""
        return f"postgresql://postgres@/{database}?host={self.folder}&port={self.port}"

    def create_database(self, name):
        self._as_postgres([f"{PG_BIN}/createdb", "-h", self.folder, "-p", str(self.port), name])
        return self.url(name)

    def query(self, database, sql):
        """The rows of `sql` (psql -At): one list of column texts per row."""
        out = self._as_postgres([f"{PG_BIN}/psql", "-h", self.folder, "-p", str(self.port), "-d", database, "-At",
                                 "-F", "\t", "-c", sql]).stdout
        return [line.split("\t") for line in out.splitlines() if line]


def read_job_row(daemon, series_uid):
    """The newest job of a series as the index holds it: {id, state, attempts, interruptions}."""
    with daemon.index() as db:
        row = db.execute("SELECT id, state, attempts, interruptions FROM jobs WHERE series_instance_uid = ?"
                         " ORDER BY id DESC LIMIT 1", (series_uid,)).fetchone()
    if row is None:
        fail(f"no job for series {series_uid}")
    return dict(row)


def normalise_job(j):
    """A job of the HTTP API with the names the tests use: id, state, progress, series, derived (list of
    Series Instance UIDs), error."""
    series = j.get("series_instance_uid", j.get("series", ""))
    if isinstance(series, dict):
        series = series.get("series_instance_uid", series.get("uid", ""))
    derived = j.get("derived_series", j.get("derived", [])) or []
    derived = [d.get("series_instance_uid", d.get("uid", "")) if isinstance(d, dict) else d for d in derived]
    return {"id": int(j.get("id", 0)), "state": j.get("state", ""), "progress": float(j.get("progress", 0) or 0),
            "series": series, "derived": derived, "error": j.get("error", "") or "", "raw": j}


def parse_metrics(text):
    """{'name' or 'name{labels}': value} of a text exposition, labels as written by the exporter."""
    out = {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        key, _, value = line.rpartition(" ")
        try:
            out[key] = float(value)
        except ValueError:
            pass
    return out


def metric_sum(metrics, name):
    """The sum of every sample of `name`, whatever its labels."""
    return sum(v for k, v in metrics.items() if k == name or k.startswith(name + "{"))


def vm_hwm(pid):
    """The peak resident memory (VmHWM) of process `pid`, in bytes."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    fail(f"no VmHWM in /proc/{pid}/status")


# --- DICOM files ---------------------------------------------------------------------------------------------

def read(path, pixels=True):
    import pydicom
    return pydicom.dcmread(path, stop_before_pixels=not pixels)


def synth(cli, out, width, height, *extra):
    """`scalestain synth` into a fresh folder; returns the DICOM files written."""
    fresh_dir(out)
    run([cli, "synth", "--out", out, "--width", str(width), "--height", str(height), *extra], timeout=300)
    files = dicom_files(out)
    if not files:
        fail(f"scalestain synth wrote no DICOM file to {out}")
    return files


def dataset_digest(path):
    """sha256 of a Part 10 file's data set as encoded (after the File Meta Information group), with its
    transfer syntax: equal digests mean the same object sent in the same encoding, whatever meta header a
    receiver wrote."""
    import pydicom
    with open(path, "rb") as f:
        data = f.read()
    ds = pydicom.dcmread(path, stop_before_pixels=True)
    # The meta group's length is in (0002,0000), after the 128-byte preamble, "DICM" and its own 12 bytes.
    meta_end = 132 + 12 + int(ds.file_meta.FileMetaInformationGroupLength)
    return str(ds.file_meta.TransferSyntaxUID), hashlib.sha256(data[meta_end:]).hexdigest()


def storescu(port, files, calling_ae="E2ESCU", called_ae=DAEMON_AE, check=True, timeout=TOOL_TIMEOUT, options=()):
    """Sends files to the daemon with storescu -R, one association per transfer syntax (each proposing the
    files' own syntax), with storescu's `options` (+tls ... for a TLS port). Returns the storescu results."""
    by_syntax = {}
    for f in files:
        by_syntax.setdefault(str(read(f, pixels=False).file_meta.TransferSyntaxUID), []).append(f)
    results = []
    for syntax, group in sorted(by_syntax.items()):
        option = PROPOSE_OPTION.get(syntax)
        cmd = ["storescu", "-v", "-R", *options, *([option] if option else []), "-aet", calling_ae, "-aec", called_ae,
               "127.0.0.1", str(port), *group]
        results.append(run(cmd, check=check, timeout=timeout))
    return results


def acknowledged_files(storescu_output):
    """Files storescu -v reported as stored: 'Sending file: F' followed by 'Received Store Response
    (Success)' (warnings count too, as the SCP kept the instance)."""
    acked, current = [], None
    for line in storescu_output.splitlines():
        m = re.search(r"Sending file: (.+)$", line)
        if m:
            current = m.group(1).strip()
            continue
        m = re.search(r"Received Store Response \((\w+)", line)
        if m and current:
            if m.group(1) in ("Success", "Warning"):
                acked.append(current)
            current = None
    return acked


def uid_copies(source, out_dir, count, series_uid=None):
    """`count` copies of `source` with new SOP Instance UIDs (and all in one new series when series_uid is
    given), written in the source's encoding; returns their paths."""
    import pydicom
    from pydicom.uid import generate_uid
    os.makedirs(out_dir, exist_ok=True)
    ds = pydicom.dcmread(source)
    paths = []
    for i in range(count):
        ds.SOPInstanceUID = generate_uid(prefix="1.2.826.0.1.3680043.8.498.")
        ds.file_meta.MediaStorageSOPInstanceUID = ds.SOPInstanceUID
        if series_uid:
            ds.SeriesInstanceUID = series_uid
        ds.InstanceNumber = i + 1
        path = os.path.join(out_dir, f"copy-{i:03d}.dcm")
        ds.save_as(path, write_like_original=True)
        paths.append(path)
    return paths


def dciodvfy_errors(path):
    """Lines of dciodvfy -new's report that start with 'Error'."""
    return scalestain_testlib.dciodvfy_errors(path, "-new")


# --- DICOMweb ---------------------------------------------------------------------------------------------

def multipart_parts(content_type, body):
    """The (header text, payload) parts of a multipart `body` whose Content-Type is `content_type`; fails
    without a boundary or when the body is not closed by it."""
    boundary = [p.split("=", 1)[1].strip('"') for p in content_type.split(";") if p.strip().startswith("boundary=")]
    if not boundary:
        fail(f"multipart answer without a boundary: {content_type}")
    delimiter = b"--" + boundary[0].encode()
    parts = []
    for chunk in body.split(delimiter)[1:]:
        if chunk.startswith(b"--"):
            return parts
        head, _, payload = chunk[2:].partition(b"\r\n\r\n")
        parts.append((head.decode(), payload[:-2]))
    fail("the multipart answer is not closed by its boundary")


# --- DCMTK query/retrieve -------------------------------------------------------------------------------------

def findscu(port, level, keys, work, called_ae=DAEMON_AE):
    """C-FIND Study Root at `level` with `keys` ({keyword: value, '' = return key}); returns the response
    data sets (pydicom) that findscu extracted."""
    out = fresh_dir(os.path.join(work, f"find-{time.monotonic_ns()}"))
    cmd = ["findscu", "-S", "-aet", "E2EFIND", "-aec", called_ae, "-X", "-od", out,
           "-k", f"QueryRetrieveLevel={level}"]
    for k, v in keys.items():
        cmd += ["-k", f"{k}={v}" if v != "" else k]
    cmd += ["127.0.0.1", str(port)]
    run(cmd)
    return [read(p) for p in sorted(glob.glob(os.path.join(out, "rsp*.dcm")))]
