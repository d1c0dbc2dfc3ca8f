"""A series rerun replaces what the earlier run derived, in the store, in C-FIND and at the destinations.

A synthetic 2048x2048 slide (levels 2048, 1024, 512, 256; 40x, 20x, 10x, 5x) is sent without its 1024 level,
as a scanner whose middle level arrives late would: the daemon sees the gap, defers the job
(event=job_deferred) for jobs.incomplete_grace_seconds, then converts it anyway (pyramids 40x and 10x, the
10x one starting from the second level there is). The 1024 level then arrives and the series is converted again:
40x, 20x and 10x, the 10x pyramid now from the third level, so under another Series Instance UID. Checked:
- the store, the index and C-FIND (findscu, series and image level) hold exactly one derived series per
  sensitivity, none of the first run's 10x instances, and no two series of the study share a Series Number;
- the plain storescp destination, which received the first run's series, receives an IOCM rejection note:
  Key Object Selection Document (1.2.840.10008.5.1.4.1.1.88.59), Concept Name (113001, DCM, "Rejected for
  Quality Reasons"), whose Current Requested Procedure Evidence Sequence and IMAGE content items list exactly
  the withdrawn instances (pydicom), and which dciodvfy reports no error for.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 180
KOS = "1.2.840.10008.5.1.4.1.1.88.59"
LATE_LEVEL_COLUMNS = 1024
GRACE_SECONDS = 3


def start_storescp(procs, ae, port, out_dir):
    lib.LoggedProcess(procs, ["storescp", "-aet", ae, "-od", out_dir, str(port)])
    lib.wait_until(lambda: lib.run(["echoscu", "-aec", ae, "127.0.0.1", str(port)], check=False).returncode == 0,
                   30, f"storescp {ae} on port {port}")


def derived_rows(daemon, source_series):
    with daemon.index() as db:
        return [dict(r) for r in db.execute(
            "SELECT i.sop_instance_uid, i.series_instance_uid, i.path, s.series_description, s.series_number,"
            " s.modality FROM instances i JOIN series s USING (series_instance_uid)"
            " WHERE i.origin = 'derived' AND i.derived_from_series = ?", (source_series,))]


def wait_job_after(daemon, series, after_id):
    def done():
        jobs = [j for j in daemon.jobs() if j["series"] == series and j["id"] > after_id]
        if jobs and jobs[0]["state"] in ("failed", "skipped"):
            lib.fail(f"the rerun ended {jobs[0]['state']}: {jobs[0]['error']}")
        return jobs[0] if jobs and jobs[0]["state"] == "done" else None
    return lib.wait_until(done, JOB_TIMEOUT, f"a job of {series} newer than {after_id} to be done", interval=0.5,
                          log=daemon)


def received_by_sop(folder):
    return {str(lib.read(p, pixels=False).SOPInstanceUID): p for p in lib.dicom_files(folder)}


def wait_delivered(daemon, folder, sops, what):
    def delivered():
        if daemon.metrics().get("scalestain_outbox_depth", 1) != 0:
            return None
        got = received_by_sop(folder)
        return got if set(sops) <= set(got) else None
    return lib.wait_until(delivered, 90, what, interval=0.5, log=daemon)


def body(args, procs):
    lib.require_tools("storescu", "storescp", "echoscu", "findscu", "dciodvfy")
    work = lib.fresh_dir(args.work)
    dest_port = lib.free_port()
    dest_dir = lib.fresh_dir(os.path.join(work, "dest"))
    start_storescp(procs, "PLAIN", dest_port, dest_dir)

    slide = lib.synth(args.cli, os.path.join(work, "slide"), 2048, 2048, "--seed", "3")
    headers = {f: lib.read(f, pixels=False) for f in slide}
    series = str(headers[slide[0]].SeriesInstanceUID)
    study = str(headers[slide[0]].StudyInstanceUID)
    late = [f for f in slide if int(headers[f].TotalPixelMatrixColumns) == LATE_LEVEL_COLUMNS]
    early = [f for f in slide if f not in late]
    lib.check(late and early, f"the synthetic slide has no {LATE_LEVEL_COLUMNS}-column level to hold back")

    settings = ["jobs.stable_seconds=1", "outbox.retry_initial_seconds=1", "outbox.retry_max_seconds=2",
                "destinations.plain.ae_title=PLAIN", "destinations.plain.host=127.0.0.1",
                f"destinations.plain.port={dest_port}", f"jobs.incomplete_grace_seconds={GRACE_SECONDS}"]
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=settings)

    lib.storescu(daemon.dicom_port, early)
    first_job = daemon.wait_jobs_finished({series}, JOB_TIMEOUT)[series]
    first = {r["sop_instance_uid"]: r for r in derived_rows(daemon, series)}
    lib.check(daemon.logged("event=job_deferred", f"series={series}"),
              "the job of the series with a missing level was not deferred")
    raw = first_job["raw"]
    lib.check(raw["finished_at_ms"] - raw["created_at_ms"] >= GRACE_SECONDS * 1000 - 1500,
              f"the incomplete series was converted {raw['finished_at_ms'] - raw['created_at_ms']} ms after its job "
              f"was queued, before the {GRACE_SECONDS} s grace")
    wait_delivered(daemon, dest_dir, first, f"the first run's {len(first)} derived instances at storescp")
    print(f"first run (without the {LATE_LEVEL_COLUMNS} level): "
          f"{sorted({r['series_description'] for r in first.values()})}")

    lib.storescu(daemon.dicom_port, late)
    second_job = wait_job_after(daemon, series, first_job["id"])
    current = derived_rows(daemon, series)
    current_series = set(second_job["derived"])
    stale = {sop: r for sop, r in first.items() if r["series_instance_uid"] not in current_series}
    lib.check(stale, "the rerun wrote every series of the first run again: nothing to replace, the test proves "
              "nothing")

    # The store and the index: one derived series per sensitivity, nothing of the stale ones.
    pyramids = [r for r in current if r["modality"] != "KO"]
    by_description = {}
    for r in pyramids:
        by_description.setdefault(r["series_description"], set()).add(r["series_instance_uid"])
    duplicated = {d: s for d, s in by_description.items() if len(s) != 1}
    lib.check(not duplicated, f"sensitivities with more than one derived series in the store: {duplicated}")
    lib.check({r["series_instance_uid"] for r in pyramids} == current_series,
              f"stored derived series {sorted({r['series_instance_uid'] for r in pyramids})} are not the rerun's "
              f"{sorted(current_series)}")
    lib.check(not set(stale) & {r["sop_instance_uid"] for r in current}, "stale instances are still indexed")
    for r in stale.values():
        lib.check(not os.path.exists(os.path.join(daemon.storage, r["path"])), f"stale file {r['path']} remains")
    with daemon.index() as db:
        numbers = [r[0] for r in db.execute("SELECT series_number FROM series WHERE study_instance_uid = ?", (study,))]
    lib.check(len(numbers) == len(set(numbers)), f"Series Numbers repeat in the study: {sorted(numbers)}")

    # C-FIND: the same picture.
    found = lib.findscu(daemon.dicom_port, "SERIES", {"StudyInstanceUID": study, "SeriesInstanceUID": "",
                                                      "SeriesDescription": "", "SeriesNumber": "", "Modality": ""},
                        work)
    found_sm = [ds for ds in found if str(ds.Modality) == "SM" and str(ds.SeriesInstanceUID) != series]
    descriptions = [str(ds.SeriesDescription) for ds in found_sm]
    lib.check(len(descriptions) == len(set(descriptions)) == len(current_series),
              f"C-FIND lists derived series {sorted(descriptions)}, expected one per sensitivity "
              f"({len(current_series)})")
    lib.check(not {str(ds.SeriesInstanceUID) for ds in found} & {r["series_instance_uid"] for r in stale.values()},
              "C-FIND still lists a stale series")
    for stale_series in {r["series_instance_uid"] for r in stale.values()}:
        images = lib.findscu(daemon.dicom_port, "IMAGE", {"StudyInstanceUID": study,
                                                          "SeriesInstanceUID": stale_series, "SOPInstanceUID": ""},
                             work)
        lib.check(not images, f"C-FIND at image level finds {len(images)} instances of stale series {stale_series}")
    print(f"rerun: {sorted(by_description)} stored and found once each; {len(stale)} stale instances withdrawn")

    # The destination: the rejection note for exactly the stale instances.
    def note_arrived():
        notes = [p for p in lib.dicom_files(dest_dir) if str(lib.read(p, pixels=False).SOPClassUID) == KOS]
        return notes if notes and daemon.metrics().get("scalestain_outbox_depth", 1) == 0 else None
    notes = lib.wait_until(note_arrived, 90, "the rejection note at storescp", interval=0.5, log=daemon)
    lib.check(len(notes) == 1, f"{len(notes)} rejection notes arrived, expected 1")
    note = lib.read(notes[0])
    concept = note.ConceptNameCodeSequence[0]
    lib.check((str(concept.CodeValue), str(concept.CodingSchemeDesignator), str(concept.CodeMeaning)) ==
              ("113001", "DCM", "Rejected for Quality Reasons"), f"the note's concept name is {concept}")
    lib.check(str(note.StudyInstanceUID) == study and str(note.Modality) == "KO", "the note is not a KO of the study")
    evidence = {}
    for st in note.CurrentRequestedProcedureEvidenceSequence:
        lib.check(str(st.StudyInstanceUID) == study, f"evidence of another study {st.StudyInstanceUID}")
        for se in st.ReferencedSeriesSequence:
            for sop in se.ReferencedSOPSequence:
                evidence[str(sop.ReferencedSOPInstanceUID)] = (str(se.SeriesInstanceUID), str(sop.ReferencedSOPClassUID))
    lib.check(set(evidence) == set(stale), f"the note's evidence lists {len(evidence)} instances, "
              f"{len(set(evidence) ^ set(stale))} differ from the {len(stale)} withdrawn")
    for sop, (series_uid, _) in evidence.items():
        lib.check(series_uid == stale[sop]["series_instance_uid"], f"{sop} listed under the wrong series")
    items = {str(i.ReferencedSOPSequence[0].ReferencedSOPInstanceUID) for i in note.ContentSequence
             if str(i.ValueType) == "IMAGE" and str(i.RelationshipType) == "CONTAINS"}
    lib.check(items == set(stale), "the note's IMAGE content items are not the withdrawn instances")
    errors = lib.dciodvfy_errors(notes[0])
    lib.check(not errors, "dciodvfy reports for the rejection note:\n" + "\n".join(errors))
    print(f"rejection note {note.SOPInstanceUID} at storescp lists the {len(stale)} withdrawn instances; "
          "dciodvfy clean")
    lib.check(daemon.stop() == 0, "scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
