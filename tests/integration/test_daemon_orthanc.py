"""scalestaind next to a real PACS: Debian's Orthanc (/usr/sbin/Orthanc) on loopback.

Orthanc runs with a temporary configuration (its own storage folder, free HTTP and DICOM ports, the daemon
in DicomModalities as "scalestain"); the daemon's only destination is Orthanc. A synthetic H-DAB slide is
uploaded to Orthanc over REST (POST /instances), Orthanc is asked to send its series to the daemon
(POST /modalities/scalestain/store), the daemon converts it and sends the derived series back by C-STORE.
Checked: the job ends done; every derived series the job lists shows up in Orthanc's GET /series with
Modality SM, our Series Description ("Scale Stain ...") and all its instances (as many as the daemon
stored), and Orthanc's copy of a derived instance has the daemon's pixel data. Skipped when Orthanc is not
installed.
"""
import hashlib
import json
import os
import sys
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

ORTHANC = "/usr/sbin/Orthanc"
ORTHANC_AE = "E2EORTHANC"
TIMEOUT = 180


class Orthanc:
    def __init__(self, procs, work, daemon_port):
        self.http_port, self.dicom_port = lib.free_port(), lib.free_port()
        storage = lib.fresh_dir(os.path.join(work, "orthanc-db"))
        config = {
            "Name": "scalestain-e2e", "StorageDirectory": storage, "IndexDirectory": storage,
            "HttpPort": self.http_port, "DicomPort": self.dicom_port, "DicomAet": ORTHANC_AE,
            "RemoteAccessAllowed": False, "AuthenticationEnabled": False,
            "DicomModalities": {"scalestain": {"AET": lib.DAEMON_AE, "Host": "127.0.0.1", "Port": daemon_port}},
            "DicomAlwaysAllowStore": True, "DicomCheckCalledAet": False, "DicomScuTimeout": 60,
            "StableAge": 2, "Plugins": [],
        }
        path = os.path.join(work, "orthanc.json")
        with open(path, "w") as f:
            json.dump(config, f, indent=2)
        self.process = lib.LoggedProcess(procs, [ORTHANC, path])
        lib.wait_until(self._up, 60, "Orthanc's REST API", interval=0.3)

    def _up(self):
        if not self.process.alive():
            lib.fail("Orthanc exited; its log:\n" + self.process.log())
        try:
            return self.request("GET", "/system", quiet=True)
        except OSError:
            return None

    def request(self, method, path, body=None, content_type="application/json", quiet=False, timeout=120):
        data = json.dumps(body).encode() if isinstance(body, (dict, list)) else body
        req = urllib.request.Request(f"http://127.0.0.1:{self.http_port}{path}", data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", content_type)
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                raw = r.read()
        except urllib.error.HTTPError as e:
            if quiet:
                return None
            lib.fail(f"Orthanc {method} {path} answered {e.code}: {e.read().decode(errors='replace')}")
        ctype = r.headers.get("Content-Type", "")
        return json.loads(raw) if ctype.startswith("application/json") else raw


def body(args, procs):
    if not os.access(ORTHANC, os.X_OK):
        lib.fail(f"Orthanc is not installed ({ORTHANC}); apt-get install orthanc")
    lib.require_tools("echoscu")
    work = lib.fresh_dir(args.work)
    slide = lib.synth(args.cli, os.path.join(work, "slide"), 1200, 800, "--seed", "9")
    series_uid = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)

    daemon_port = lib.free_port()
    orthanc = Orthanc(procs, work, daemon_port)
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), dicom_port=daemon_port, settings=[
        "jobs.stable_seconds=2", f"destinations.orthanc.ae_title={ORTHANC_AE}",
        "destinations.orthanc.host=127.0.0.1", f"destinations.orthanc.port={orthanc.dicom_port}",
        "outbox.retry_initial_seconds=1", "outbox.retry_max_seconds=5"])

    uploaded = [orthanc.request("POST", "/instances", open(f, "rb").read(), "application/dicom") for f in slide]
    source_ids = {u["ParentSeries"] for u in uploaded}
    if len(source_ids) != 1:
        lib.fail(f"Orthanc put the {len(slide)} uploaded instances in series {source_ids}")
    answer = orthanc.request("POST", "/modalities/scalestain/store",
                             {"Resources": sorted(source_ids), "Synchronous": True})
    print(f"Orthanc sent series {series_uid} to the daemon: {answer}")

    job = daemon.wait_jobs_finished({series_uid}, TIMEOUT)[series_uid]
    if not job["derived"]:
        lib.fail(f"the done job lists no derived series: {job['raw']}")
    with daemon.index() as db:
        expected = {s: db.execute("SELECT count(*) FROM instances WHERE series_instance_uid = ?", (s,)).fetchone()[0]
                    for s in job["derived"]}

    def all_in_orthanc():
        found = {}
        for s in orthanc.request("GET", "/series?expand"):
            uid = s["MainDicomTags"].get("SeriesInstanceUID")
            if uid in expected:
                found[uid] = s
        if set(found) == set(expected) and all(len(found[u]["Instances"]) == n for u, n in expected.items()):
            return found
        return None

    found = lib.wait_until(all_in_orthanc, TIMEOUT, f"the derived series {sorted(expected)} in Orthanc", interval=1)
    for uid, s in found.items():
        tags = s["MainDicomTags"]
        if tags.get("Modality") != "SM" or not tags.get("SeriesDescription", "").startswith("Scale Stain"):
            lib.fail(f"Orthanc has derived series {uid} with Modality {tags.get('Modality')!r} and description "
                     f"{tags.get('SeriesDescription')!r}")
    # One derived instance compared with the daemon's stored copy, through Orthanc's file download.
    uid = sorted(found)[0]
    instance_id = found[uid]["Instances"][0]
    theirs = orthanc.request("GET", f"/instances/{instance_id}/file")
    path = os.path.join(work, "from-orthanc.dcm")
    with open(path, "wb") as f:
        f.write(theirs)
    ours_sop = str(lib.read(path, pixels=False).SOPInstanceUID)
    with daemon.index() as db:
        row = db.execute("SELECT path FROM instances WHERE sop_instance_uid = ?", (ours_sop,)).fetchone()
    if row is None:
        lib.fail(f"Orthanc holds derived instance {ours_sop}, which the daemon did not store")
    ours = lib.read(os.path.join(daemon.storage, row["path"]))
    if hashlib.sha256(lib.read(path).PixelData).digest() != hashlib.sha256(ours.PixelData).digest():
        lib.fail(f"Orthanc's copy of {ours_sop} has other pixel data than the daemon's")
    print(f"Orthanc received {len(found)} derived series ({sum(expected.values())} instances), Modality SM, "
          f"'{found[uid]['MainDicomTags']['SeriesDescription']}'")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
