"""scalestaind's DICOMweb against a hostile client, end to end on one daemon (conversion jobs held back, so
that only the requests below use memory):

- amplification: a 14 KB GET listing one frame 7,000 times is refused with 413 and a JSON error; the
  largest allowed request (http.max_frames_per_request=1000 frames of a JPEG slide, each decoded to
  native samples: about 200 MB) is streamed, with the daemon's peak RSS (VmHWM, reset through
  /proc/<pid>/clear_refs before the request) less than 64 MiB above its resident size before it, and every
  part equal to pydicom's decode of that frame (within a JPEG decoder's rounding); HEAD of it gets the
  header alone and the connection serves the next request (keep-alive);
- the per-client limit (http.max_concurrent_per_client=2): with two large frames answers in progress (not
  read, so the server cannot finish them), a third costly request is 503 with Retry-After while QIDO-RS
  still answers; once one answer is read out, a costly request passes again;
- QIDO-RS on binary attributes (?7FE00010=1, ?PixelData=, ?includefield=PixelData) answers 200 with JSON
  and no Pixel Data, and a key it cannot match (?Rows=1, ?Manufacturer=zzz) is named in a Warning header;
- C-FIND (findscu) with binary, private and numeric return keys and unmatched keys ends in Success.
"""
import http.client
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

MAX_FRAMES = 1000
RSS_BOUND = 64 << 20


def status_field(pid, name):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(name + ":"):
                return int(line.split()[1]) * 1024
    lib.fail(f"/proc/{pid}/status has no {name}")


def connect(daemon):
    return http.client.HTTPConnection("127.0.0.1", daemon.http_port, timeout=120)


def get(conn, path, headers=None, method="GET"):
    conn.request(method, path, headers=headers or {})
    r = conn.getresponse()
    return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()


def body(args, procs):
    lib.require_tools("storescu", "findscu")
    import numpy as np
    import pydicom
    from pydicom.pixel_data_handlers.util import convert_color_space

    work = lib.fresh_dir(args.work)
    files = lib.synth(args.cli, os.path.join(work, "synth"), 1300, 900, "--tile", "256", "--seed", "5")
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=[
        "jobs.stable_seconds=86400", f"http.max_frames_per_request={MAX_FRAMES}",
        "http.max_concurrent_per_client=2"])
    lib.storescu(daemon.dicom_port, files, calling_ae="E2EBOUND")
    # The full-resolution level: the one with the most frames.
    datasets = [pydicom.dcmread(f) for f in files]
    ds = max(datasets, key=lambda d: int(d.get("NumberOfFrames", 1)))
    n = int(ds.NumberOfFrames)
    study, series, sop = str(ds.StudyInstanceUID), str(ds.SeriesInstanceUID), str(ds.SOPInstanceUID)
    instance = f"/dicom-web/studies/{study}/series/{series}/instances/{sop}"
    native = {"Accept": 'multipart/related; type="application/octet-stream"; transfer-syntax=1.2.840.10008.1.2.1'}
    pid = daemon.proc.pid

    # Amplification refused before anything is read.
    conn = connect(daemon)
    status, headers, payload = get(conn, f"{instance}/frames/" + ",".join(["1"] * 7000), native)
    if status != 413 or json.loads(payload).get("error") != "too_many_frames":
        lib.fail(f"7,000 frames answered {status}: {payload[:300]!r}")
    print(f"7,000 frames in one request: 413 {json.loads(payload)['message']}")

    # The largest allowed request, every frame decoded, streamed within bounded memory.
    wanted = [1 + i % n for i in range(MAX_FRAMES)]
    path = f"{instance}/frames/" + ",".join(map(str, wanted))
    status, _, _ = get(conn, f"{instance}/frames/1,2", native)  # warm-up: the instance opened, a decoder used
    if status != 200:
        lib.fail(f"warm-up frames answered {status}")
    with open(f"/proc/{pid}/clear_refs", "w") as f:
        f.write("5")  # resets VmHWM to the current resident size
    idle = status_field(pid, "VmRSS")
    status, headers, payload = get(conn, path, native)
    peak = status_field(pid, "VmHWM")
    if status != 200:
        lib.fail(f"{MAX_FRAMES} frames answered {status}: {payload[:300]!r}")
    if headers.get("transfer-encoding") != "chunked" or "content-length" in headers:
        lib.fail(f"the frames answer is not streamed (chunked): {headers}")
    growth = peak - idle
    print(f"{MAX_FRAMES} decoded frames: {len(payload) / 2**20:.0f} MiB answered, "
          f"peak RSS {growth / 2**20:.1f} MiB above the {idle / 2**20:.0f} MiB before")
    if growth >= RSS_BOUND:
        lib.fail(f"answering {len(payload)} bytes raised the peak RSS by {growth} bytes (bound {RSS_BOUND})")
    parts = lib.multipart_parts(headers["content-type"], payload)
    if len(parts) != MAX_FRAMES:
        lib.fail(f"{len(parts)} parts for {MAX_FRAMES} frames")
    theirs = ds.pixel_array
    if str(ds.PhotometricInterpretation).startswith("YBR"):
        theirs = convert_color_space(theirs, "YBR_FULL", "RGB")
    for (head, part), frame in zip(parts, wanted):
        if not head.rstrip().endswith(f"/frames/{frame}"):
            lib.fail(f"part for frame {frame} has the header {head!r}")
        ours = np.frombuffer(part, np.uint8).reshape(theirs[frame - 1].shape)
        diff = np.abs(ours.astype(int) - theirs[frame - 1].astype(int))
        if diff.mean() > 1.5 or diff.max() > 16:
            lib.fail(f"frame {frame} differs from pydicom's decode: mean {diff.mean():.2f}, max {diff.max()}")
    print(f"the {MAX_FRAMES} parts equal pydicom's decode of frames 1..{n}")
    # HEAD: the header alone, no frame decoded, and the connection goes on.
    status, headers, payload = get(conn, path, native, method="HEAD")
    if status != 200 or payload or not headers.get("content-type", "").startswith("multipart/related"):
        lib.fail(f"HEAD of the frames answered {status} {headers} {payload[:100]!r}")
    status, headers, payload = get(conn, f"{instance}/frames/3", native)
    if status != 200 or len(lib.multipart_parts(headers["content-type"], payload)) != 1:
        lib.fail(f"the request after HEAD on the same connection answered {status}")
    conn.close()

    # Per-client limit: two answers of ~200 MB each stay in progress while they are not read.
    held = []
    for _ in range(2):
        c = connect(daemon)
        c.request("GET", path, headers=native)
        r = c.getresponse()  # the header only; the body waits in the server
        if r.status != 200:
            lib.fail(f"a held frames request answered {r.status}")
        held.append((c, r))
    other = connect(daemon)
    status, headers, payload = get(other, f"{instance}/frames/1/rendered")
    if status != 503 or headers.get("retry-after") != "1" or "max_concurrent_per_client" not in payload.decode():
        lib.fail(f"a third costly request of the client answered {status} {headers}: {payload[:300]!r}")
    status, _, _ = get(other, "/dicom-web/studies")
    if status != 200:
        lib.fail(f"QIDO-RS beside the held answers answered {status}")
    whole = held[0][1].read()  # read out: its slot is free again
    if len(lib.multipart_parts(held[0][1].getheader("Content-Type"), whole)) != MAX_FRAMES:
        lib.fail("the first held answer is not whole")
    status, _, _ = get(other, f"{instance}/frames/1/rendered")
    if status != 200:
        lib.fail(f"a costly request once a slot is free answered {status}")
    for c, _ in held:
        c.close()
    other.close()
    print("per-client limit: third costly request 503 with Retry-After, passes again once one answer is read")

    # QIDO-RS: binary attributes never inlined, unmatched keys named.
    conn = connect(daemon)
    for query in ("7FE00010=1", "PixelData=", "includefield=PixelData", "includefield=all,7FE00010"):
        for level in ("studies", "series", "instances"):
            status, headers, payload = get(conn, f"/dicom-web/{level}?{query}")
            if status != 200:
                lib.fail(f"/{level}?{query} answered {status}: {payload[:300]!r}")
            answer = json.loads(payload)
            if not answer or any("7FE00010" in a for a in answer):
                lib.fail(f"/{level}?{query}: {payload[:300]!r}")
    for query, name in (("Rows=1", "Rows"), ("Manufacturer=zzz", "Manufacturer")):
        status, headers, payload = get(conn, f"/dicom-web/instances?{query}")
        if status != 200 or not headers.get("warning", "").startswith("299 ") or name not in headers["warning"]:
            lib.fail(f"/instances?{query} answered {status} with Warning {headers.get('warning')!r}")
    conn.close()
    print(f"QIDO-RS: binary keys answered without Pixel Data; Warning: {headers['warning']}")

    # C-FIND with the same kinds of keys.
    for keys in (["Rows", "EncapsulatedDocument"], ["Manufacturer=zzz", "(0009,1010)"], ["Columns", "NumberOfFrames",
                                                                            "ReferencedSeriesSequence"]):
        cmd = ["findscu", "-v", "-S", "-aet", "E2EFIND", "-aec", lib.DAEMON_AE, "-k", "QueryRetrieveLevel=IMAGE",
               "-k", f"SOPInstanceUID={sop}"]
        for k in keys:
            cmd += ["-k", k]
        out = lib.run(cmd + ["127.0.0.1", str(daemon.dicom_port)], check=False)
        text = out.stdout + out.stderr
        if "Received Final Find Response (Success)" not in text or "Find Response: 1 (Pending)" not in text:
            lib.fail(f"C-FIND with {keys} did not end in one match and Success:\n{text[-2000:]}")
    print("C-FIND with binary, private, numeric and unmatched keys: one match, Success")
    daemon.stop()


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
