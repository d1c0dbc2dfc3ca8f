"""scalestaind's receive-convert path, checked with tools that share no code with it: DCMTK's storescu sends,
dciodvfy checks the derived instances, pydicom reads their sizes, and the daemon's own HTTP API and logs are
compared against what was sent.

The daemon runs on ephemeral ports (read back from its event=dicom_listening / http_listening lines) with a
temporary storage folder and jobs.stable_seconds=1. Sent: tests/data/dicom/w2d_jpeg.dicom (JPEG baseline) and
a small synthetic slide (`scalestain synth`, JPEG, several levels). Checked:
- every instance is acknowledged; each series becomes one job that ends done with derived series;
- the derived instances are in storage under their series, pass dciodvfy (no line starting "Error") and are
  DERIVED VL WSI;
- /metrics: instances received, jobs done, megapixels processed = the start levels' pixels (from pydicom);
- the same file sent again is answered success and stored once (event=instance_duplicate);
- a malformed instance (a letter in its Study Instance UID) is refused with 0xC000 and a log line naming its
  SOP Instance UID, and counted under reason cannot_understand;
- /readyz is ready (storage, index, DICOM port); SIGTERM: exit 0, DICOM listening before HTTP, event=stopped
  last.
"""
import glob
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

START_TIMEOUT = 30
JOB_TIMEOUT = 180
AE = "SCALESTAIN"


class Daemon:
    """scalestaind with its log lines collected on a thread."""

    def __init__(self, path, settings):
        self.proc = subprocess.Popen([path] + [a for s in settings for a in ("--set", s)],
                                     stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
        self.lines = []
        self.ports = {}
        self.ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            m = re.search(r"\bevent=(dicom|http)_listening\b.*\bport=(\d+)", line)
            if m:
                self.ports[m.group(1)] = int(m.group(2))
                if len(self.ports) == 2:
                    self.ready.set()
        self.ready.set()

    def events(self):
        return [m.group(1) for m in (re.search(r"\bevent=(\S+)", l) for l in self.lines) if m]

    def logged(self, *parts):
        return any(all(p in l for p in parts) for l in self.lines)

    def get(self, path):
        with urllib.request.urlopen(f"http://127.0.0.1:{self.ports['http']}{path}", timeout=10) as r:
            return r.read().decode()

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                return self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                return None
        return self.proc.returncode


def storescu(port, files, jpeg):
    args = ["storescu", "-R", "-aet", "INGEST", "-aec", AE] + (["-xy"] if jpeg else []) + \
        ["127.0.0.1", str(port)] + files
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def metric(text, name):
    m = re.search(rf"^{re.escape(name)} (\S+)$", text, re.M)
    return float(m.group(1)) if m else None


def wait_for_jobs(daemon, count, fail):
    deadline = time.time() + JOB_TIMEOUT
    jobs = []
    while time.time() < deadline:
        jobs = json.loads(daemon.get("/api/v1/jobs"))["jobs"]
        if len(jobs) >= count and all(j["state"] in ("done", "failed", "skipped") for j in jobs):
            return jobs
        time.sleep(0.5)
    fail.check(False, f"jobs not finished within {JOB_TIMEOUT} s: {jobs}")
    return jobs


def main():
    args = lib.parse_args()
    lib.require_modules()
    import pydicom
    daemon_path = lib.daemon_path(args.cli)
    for tool in ("storescu", "dciodvfy"):
        if not shutil.which(tool):
            lib.skip(f"{tool} not installed (dcmtk, dicom3tools)")

    work = lib.fresh_dir(args.work)
    storage = os.path.join(work, "storage")
    synth = os.path.join(work, "synth")
    lib.run_cli(args.cli, "synth", "--out", synth, "--width", "1200", "--height", "900", "--seed", "5",
                "--codec", "jpeg", "--threads", "2")
    synth_files = sorted(f for f in glob.glob(os.path.join(synth, "**", "*.dcm"), recursive=True))
    jpeg_file = os.path.join(args.data, "dicom", "w2d_jpeg.dicom")
    sent = [jpeg_file] + synth_files
    sources = {f: pydicom.dcmread(f, stop_before_pixels=True) for f in sent}

    # w2d_raw with one digit of its Study Instance UID turned into a letter: parsable, but not a valid UID.
    raw = os.path.join(args.data, "dicom", "w2d_raw.dicom")
    raw_ds = pydicom.dcmread(raw, stop_before_pixels=True)
    data = open(raw, "rb").read()
    study = raw_ds.StudyInstanceUID.encode()
    bad = os.path.join(work, "bad-study-uid.dcm")
    with open(bad, "wb") as f:
        f.write(data.replace(study, study[:-1] + b"x", 1))

    fail = lib.Failures()
    daemon = Daemon(daemon_path, ["dicom.port=0", "http.port=0", f"dicom.ae_title={AE}", f"storage.path={storage}",
                                  "storage.min_free_bytes=0", "jobs.stable_seconds=1", "jobs.threads_per_job=2"])
    try:
        if not daemon.ready.wait(START_TIMEOUT) or len(daemon.ports) != 2:
            print("FAIL: scalestaind did not report both ports; log:\n" + "\n".join(daemon.lines))
            sys.exit(1)

        ready = json.loads(daemon.get("/readyz"))
        fail.check(ready == {"ready": True, "failing": []}, f"/readyz: {ready}")
        for files, jpeg in (([jpeg_file], True), (synth_files, True)):
            r = storescu(daemon.ports["dicom"], files, jpeg)
            fail.check(r.returncode == 0, f"storescu exited {r.returncode}: {r.stderr.strip()}")
        jobs = wait_for_jobs(daemon, 2, fail)
        series_sent = {ds.SeriesInstanceUID for ds in sources.values()}
        fail.check({j["series"] for j in jobs} == series_sent, f"jobs {jobs} are not one per sent series")

        derived_files = []
        start_pixels = 0
        for job in jobs:
            fail.check(job["state"] == "done" and job["progress"] == 1 and job["error"] == "",
                       f"job {job['id']} did not finish cleanly: {job}")
            fail.check(len(job["derived_series"]) >= 1, f"job {job['id']} has no derived series")
            one = json.loads(daemon.get(f"/api/v1/jobs/{job['id']}"))
            fail.check(one == job, f"/api/v1/jobs/{job['id']} differs from the list: {one}")
            for uid in job["derived_series"]:
                files = glob.glob(os.path.join(storage, "instances", "*", uid, "*.dcm"))
                fail.check(len(files) >= 1, f"no stored files for derived series {uid}")
                levels = [pydicom.dcmread(f, stop_before_pixels=True) for f in files]
                for ds in levels:
                    fail.check(ds.SOPClassUID == lib.WSI_SOP_CLASS and ds.ImageType[0] == "DERIVED",
                               f"{ds.SOPInstanceUID} is not a DERIVED VL WSI instance")
                    fail.check(ds.SeriesInstanceUID == uid, f"{ds.SOPInstanceUID} filed under the wrong series")
                # The conversion deconvolves the start level: the source instances the Source Image Sequence
                # names (the derived series itself leaves that level out by default).
                referenced = {str(i.ReferencedSOPInstanceUID) for i in levels[0].get("SourceImageSequence", [])}
                start = [src for src in sources.values() if str(src.SOPInstanceUID) in referenced]
                fail.check(len(start) >= 1, f"derived series {uid}: Source Image Sequence names no sent instance")
                if start:
                    start_pixels += int(start[0].TotalPixelMatrixColumns) * int(start[0].TotalPixelMatrixRows)
                derived_files += files
        for f in derived_files:
            r = subprocess.run(["dciodvfy", f], capture_output=True, text=True)
            errors = [l for l in (r.stdout + r.stderr).splitlines() if l.startswith("Error")]
            fail.check(not errors, f"dciodvfy {os.path.basename(f)}: {errors}")

        metrics = daemon.get("/metrics")
        fail.check(metric(metrics, "scalestain_instances_received_total") == len(sent),
                   f"instances received {metric(metrics, 'scalestain_instances_received_total')}, sent {len(sent)}")
        fail.check(metric(metrics, 'scalestain_jobs{state="done"}') == 2, "scalestain_jobs{state=\"done\"} is not 2")
        mp = metric(metrics, "scalestain_megapixels_processed_total")
        fail.check(mp is not None and abs(mp - start_pixels / 1e6) < 1e-6,
                   f"megapixels processed {mp}, the start levels hold {start_pixels / 1e6}")
        fail.check(metric(metrics, "scalestain_job_duration_seconds_count") == 2, "job duration not observed twice")

        # The same file again: success, stored once.
        jpeg_ds = sources[jpeg_file]
        r = storescu(daemon.ports["dicom"], [jpeg_file], True)
        fail.check(r.returncode == 0, f"re-sending {jpeg_file} failed: {r.stderr.strip()}")
        copies = glob.glob(os.path.join(storage, "instances", "*", jpeg_ds.SeriesInstanceUID, "*.dcm"))
        fail.check(len(copies) == 1, f"{len(copies)} stored copies of a re-sent instance")
        fail.check(daemon.logged("event=instance_duplicate", f"sop={jpeg_ds.SOPInstanceUID}"),
                   "no event=instance_duplicate for the re-sent instance")

        # A malformed instance: refused with 0xC000, named in the log.
        r = storescu(daemon.ports["dicom"], [bad], False)
        fail.check("0xc000" in (r.stdout + r.stderr).lower() or r.returncode != 0,
                   f"storescu did not report the refusal: {r.stdout}{r.stderr}")
        time.sleep(0.5)
        fail.check(daemon.logged("event=instance_refused", f"sop={raw_ds.SOPInstanceUID}", "status=0xC000"),
                   "no event=instance_refused naming the malformed instance")
        metrics = daemon.get("/metrics")
        fail.check(metric(metrics, 'scalestain_instances_refused_total{reason="cannot_understand"}') == 1,
                   "the refusal is not counted under reason cannot_understand")
        fail.check(not glob.glob(os.path.join(storage, "instances", "*", raw_ds.SeriesInstanceUID)),
                   "the refused instance was stored")
    finally:
        code = daemon.stop()
    fail.check(code == 0, f"scalestaind exited {code} after SIGTERM")
    events = daemon.events()
    fail.check("dicom_listening" in events and "http_listening" in events and
               events.index("dicom_listening") < events.index("http_listening"),
               "DICOM did not start listening before HTTP")
    fail.check(events and events[-1] == "stopped", f"the last event is not stopped: {events[-3:]}")
    if fail.items:
        print("daemon log:\n" + "\n".join(daemon.lines[-60:]))
    fail.finish()


if __name__ == "__main__":
    main()
