"""scalestaind refuses malformed C-STOREs that DCMTK's storescu can never send (it parses a file first).

A minimal DICOM Upper Layer client, written from PS3.8 (association, P-DATA-TF, release) and PS3.7 (the
C-STORE-RQ command set, section 9.3.1), sends five C-STOREs on ONE association, in this order, to a daemon
on free ports with a fresh storage folder. The data set bytes are those of tests/data/dicom/w2d_raw.dicom
(Explicit VR Little Endian) after its File Meta Information; where a case needs another SOP Instance UID
the UID's value is replaced in place by one of the same length, so every other byte stays the file's.
1. the data set cut in the middle of Pixel Data (its first half):        0xC000 Error: Cannot understand
2. seeded random bytes as the data set:                                 0xC000 Error: Cannot understand
3. a valid data set whose SOP Instance UID is not the command's
   Affected SOP Instance UID:                                           0xA900 Data Set does not match
4. a valid data set whose C-STORE names CT Image Storage as Affected
   SOP Class on the presentation context of VL WSI:                     0x0122 SOP Class not supported
then real files mutated with pydicom (each with a fresh SOP Instance UID), refused at intake before the
success status by dicom/read/instance_validator.cpp with the status of its fault and an Error Comment that
starts with the attribute (the refusal table of docs/operator.md, "What intake refuses"):
   Rows 0 / 65535, Number of Frames 0 / 2^31-1 / off by 5, Total Pixel Matrix Columns 0 / 10^9, Samples
   per Pixel 0, Bits Allocated 7, PALETTE COLOR, no Pixel Data, TILED_SPARSE without plane positions,
   UIDs "1.2 3", "1.2\n3", "1.02.3" (refused, never rewritten into another UID), and the encapsulated
   (JPEG) data set of w2d_jpeg.dicom on the Explicit VR Little Endian context;
5. the intact data set:                                                 0x0000 Success
6. then, on a second association, a data set sent with an odd-length PDV fragment: 0xC000 for that
   instance; C-STOREs whose command has an empty or a 65-character Affected SOP Instance UID: 0xC000
   naming (0000,1000); and the same association then stores the intact data set again (a duplicate).
The statuses are the values of dimse::kCannotUnderstand, kDataSetMismatch and kSopClassNotSupported in
dicom/net/dimse_status.hpp, which dicom/net/detail/store_scp.cpp (check_received) answers; they are written here as
numbers, so that a change of the daemon's answer fails the test.
Checked after each refusal: the exact status and an Error Comment (0000,0902) that starts with the reason,
a log line event=instance_refused naming the command's SOP Instance UID with the status and the reason,
scalestain_instances_refused_total{reason=...} one higher for that reason only, nothing in storage tmp/.
At the end: the association is released (A-RELEASE-RP, the daemon logs it ended "released", no association
left active), the SQLite index and the storage folders hold exactly the intact instance (its data set
byte-identical to the file's) and nothing of the refused ones (no row, no conflict, no file, no temp file),
and the daemon exits 0 on SIGTERM.
"""
import json
import os
import random
import re
import socket
import struct
import sys
import time
import uuid

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
from dicom_ul import (A_ABORT, A_ASSOCIATE_AC, A_ASSOCIATE_RJ, A_ASSOCIATE_RQ, A_RELEASE_RP,  # noqa: E402
                      A_RELEASE_RQ, APPLICATION_CONTEXT, P_DATA_TF, ul_item, ul_items)
from dicom_ul import TEST_IMPLEMENTATION_CLASS_UID as IMPLEMENTATION_CLASS_UID  # noqa: E402

CALLING_AE = "E2EMALFORMED"
SOCKET_TIMEOUT = 30  # seconds: every read from and write to the daemon's socket is bounded by this
NO_JOBS = "jobs.stable_seconds=3600"  # the stored series must not be converted during the test

# UIDs (PS3.6 Annex A)
EXPLICIT_VR_LE = "1.2.840.10008.1.2.1"
VERIFICATION = "1.2.840.10008.1.1"
CT_IMAGE_STORAGE = "1.2.840.10008.5.1.4.1.1.2"  # a storage class the daemon does not accept
UID_ROOT = "1.2.826.0.1.3680043.8.498."

# DIMSE statuses (PS3.4 B.2.3, PS3.7 C) the daemon answers, see dicom/net/dimse_status.hpp
SUCCESS = 0x0000
CANNOT_UNDERSTAND = 0xC000      # dimse::kCannotUnderstand
DATA_SET_MISMATCH = 0xA900      # dimse::kDataSetMismatch
SOP_CLASS_NOT_SUPPORTED = 0x0122  # dimse::kSopClassNotSupported

GARBAGE_SEED = 20240613
GARBAGE_BYTES = 100_000


# --- DICOM Upper Layer client (PS3.8 section 9) ----------------------------------------------------------

# PDU types (PS3.8 9.3.1)
OUR_MAX_PDU = 16384  # the largest P-DATA-TF variable field we accept (user information sub-item 0x51)


# What the Error Comment of each refusal starts with (dicom/net/detail/store_scp.cpp, check_received).
COMMENT_START = {"cannot_understand": "data set cannot be parsed",
                 "data_set_mismatch": "data set does not match the C-STORE command",
                 "sop_class_not_supported": "C-STORE of SOP class"}

def command_element(element, value):
    """One element of group 0000, Implicit VR Little Endian: tag, 4-byte length, value (PS3.5 7.1.3)."""
    return struct.pack("<HHI", 0x0000, element, len(value)) + value


def uid_value(uid):
    """A UI value padded to even length with NUL (PS3.5 6.2)."""
    raw = uid.encode("ascii")
    return raw + b"\0" if len(raw) % 2 else raw


def c_store_rq(sop_class, sop_instance, message_id):
    """The C-STORE-RQ command set (PS3.7 9.3.1.1, E.1), always Implicit VR Little Endian (PS3.7 6.3.1)."""
    body = (command_element(0x0002, uid_value(sop_class))           # Affected SOP Class UID
            + command_element(0x0100, struct.pack("<H", 0x0001))    # Command Field: C-STORE-RQ
            + command_element(0x0110, struct.pack("<H", message_id))  # Message ID
            + command_element(0x0700, struct.pack("<H", 0x0000))    # Priority: MEDIUM
            + command_element(0x0800, struct.pack("<H", 0x0000))    # Command Data Set Type: a data set follows
            + command_element(0x1000, uid_value(sop_instance)))     # Affected SOP Instance UID
    return command_element(0x0000, struct.pack("<I", len(body))) + body  # Command Group Length first


def decode_command(raw):
    """{element number: value bytes} of an Implicit VR Little Endian group-0000 command set."""
    out, offset = {}, 0
    while offset + 8 <= len(raw):
        group, element, length = struct.unpack_from("<HHI", raw, offset)
        if group != 0x0000:
            lib.fail(f"command set holds element ({group:04X},{element:04X}) outside group 0000")
        out[element] = raw[offset + 8:offset + 8 + length]
        offset += 8 + length
    return out


def us_of(command, element):
    value = command.get(element)
    if value is None or len(value) != 2:
        lib.fail(f"the response command has no US (0000,{element:04X}): {sorted(command)}")
    return struct.unpack("<H", value)[0]


def text_of(command, element):
    return command.get(element, b"").decode("ascii", "replace").rstrip(" \0")


class UpperLayerClient:
    """An association requestor proposing one presentation context per abstract syntax, each with
    Explicit VR Little Endian only. Any protocol surprise (reject, abort, closed socket, timeout, an
    unexpected PDU) fails the test naming it; `context` describes the daemon for those messages."""

    def __init__(self, port, calling_ae, called_ae, abstract_syntaxes, context=lambda: ""):
        self.context = context
        self.proposed = {2 * i + 1: s for i, s in enumerate(abstract_syntaxes)}  # context IDs are odd (9.3.2.2)
        self.accepted = {}  # abstract syntax -> presentation context ID
        self.peer_max_pdu = 0
        try:
            self.sock = socket.create_connection(("127.0.0.1", port), timeout=SOCKET_TIMEOUT)
        except OSError as e:
            lib.fail(f"cannot connect to the daemon's DICOM port {port}: {e}")
        self.sock.settimeout(SOCKET_TIMEOUT)
        self._associate(calling_ae, called_ae)

    # PDU framing: type, reserved, 4-byte big-endian length, body (PS3.8 9.3.1)
    def _send_pdu(self, pdu_type, body):
        try:
            self.sock.sendall(struct.pack(">BBI", pdu_type, 0, len(body)) + body)
        except OSError as e:  # socket.timeout included
            lib.fail(f"sending PDU type {pdu_type} failed: {e}{self.context()}")

    def _recv_exact(self, n):
        deadline = time.monotonic() + SOCKET_TIMEOUT
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                lib.fail(f"no complete PDU from the daemon within {SOCKET_TIMEOUT} s{self.context()}")
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(n - len(buf))
            except socket.timeout:
                lib.fail(f"no complete PDU from the daemon within {SOCKET_TIMEOUT} s{self.context()}")
            except OSError as e:
                lib.fail(f"reading from the daemon failed: {e}{self.context()}")
            if not chunk:
                lib.fail(f"the daemon closed the connection{self.context()}")
            buf += chunk
        return bytes(buf)

    def _read_pdu(self, expected):
        pdu_type, _, length = struct.unpack(">BBI", self._recv_exact(6))
        if length > (1 << 24):
            lib.fail(f"PDU type {pdu_type} of implausible length {length}{self.context()}")
        body = self._recv_exact(length)
        if pdu_type == A_ABORT:
            lib.fail(f"the daemon aborted the association (A-ABORT source {body[2]}, reason {body[3]})"
                     f"{self.context()}")
        if pdu_type not in expected:
            lib.fail(f"PDU type {pdu_type} from the daemon where {expected} was expected{self.context()}")
        return pdu_type, body

    # A-ASSOCIATE-RQ / -AC / -RJ (PS3.8 9.3.2 - 9.3.4)
    def _associate(self, calling_ae, called_ae):
        contexts = b"".join(
            ul_item(0x20, bytes([pc_id, 0, 0, 0])                        # ID, reserved x3
                    + ul_item(0x30, syntax.encode("ascii"))              # abstract syntax
                    + ul_item(0x40, EXPLICIT_VR_LE.encode("ascii")))     # the one transfer syntax
            for pc_id, syntax in self.proposed.items())
        user_information = ul_item(0x50, ul_item(0x51, struct.pack(">I", OUR_MAX_PDU))  # maximum length
                                   + ul_item(0x52, IMPLEMENTATION_CLASS_UID.encode("ascii")))  # PS3.7 D.3.3.2
        body = (struct.pack(">HH", 0x0001, 0)                            # protocol version 1, reserved
                + called_ae.encode("ascii").ljust(16) + calling_ae.encode("ascii").ljust(16)
                + bytes(32)                                              # reserved
                + ul_item(0x10, APPLICATION_CONTEXT.encode("ascii")) + contexts + user_information)
        self._send_pdu(A_ASSOCIATE_RQ, body)
        pdu_type, body = self._read_pdu((A_ASSOCIATE_AC, A_ASSOCIATE_RJ))
        if pdu_type == A_ASSOCIATE_RJ:
            lib.fail(f"association rejected: result {body[1]}, source {body[2]}, reason {body[3]}{self.context()}")
        for item_type, value in ul_items(body[68:]):                     # the items follow 68 fixed bytes
            if item_type == 0x21 and value[2] == 0:                      # presentation context, accepted
                syntaxes = [v.decode("ascii").rstrip("\0") for t, v in ul_items(value[4:]) if t == 0x40]
                if syntaxes != [EXPLICIT_VR_LE] or value[0] not in self.proposed:
                    lib.fail(f"presentation context {value[0]} accepted with {syntaxes}{self.context()}")
                self.accepted[self.proposed[value[0]]] = value[0]
            elif item_type == 0x50:
                for sub_type, sub in ul_items(value):
                    if sub_type == 0x51:
                        self.peer_max_pdu = struct.unpack(">I", sub)[0]

    # P-DATA-TF (PS3.8 9.3.5, Annex E): PDVs of length, context ID, message control header, fragment
    def _send_pdvs(self, pc_id, is_command, payload):
        limit = self.peer_max_pdu or (1 << 16)  # 0: no limit (PS3.8 D.1); keep PDUs modest anyway
        # A PDV item's 4-byte length and 2 header bytes count towards the limit; fragments stay even
        # (DCMTK refuses odd ones: "Odd Fragment Length", and data elements have even lengths anyway).
        room = (min(limit, 1 << 16) - 6) & ~1
        for start in range(0, max(len(payload), 1), room):
            fragment = payload[start:start + room]
            last = start + room >= len(payload)
            control = (0x01 if is_command else 0x00) | (0x02 if last else 0x00)  # bit 0 command, bit 1 last
            self._send_pdu(P_DATA_TF, struct.pack(">IBB", len(fragment) + 2, pc_id, control) + fragment)

    def _receive_command(self):
        """The next complete command set (PDV fragments up to the last-fragment bit) and its context ID."""
        raw = b""
        while True:
            _, body = self._read_pdu((P_DATA_TF,))
            offset = 0
            while offset + 6 <= len(body):
                length, pc_id, control = struct.unpack_from(">IBB", body, offset)
                raw += body[offset + 6:offset + 4 + length]
                offset += 4 + length
                if not control & 0x01:
                    lib.fail(f"a data set PDV arrived where a response command was expected{self.context()}")
                if control & 0x02:
                    return pc_id, decode_command(raw)

    def c_store(self, context_syntax, sop_class, sop_instance, message_id, data_set):
        """Sends a C-STORE-RQ and its data set on the context of `context_syntax`; returns the C-STORE-RSP's
        (Status, Error Comment) after checking that it answers this request."""
        pc_id = self.accepted[context_syntax]
        self._send_pdvs(pc_id, True, c_store_rq(sop_class, sop_instance, message_id))
        self._send_pdvs(pc_id, False, data_set)
        rsp_pc_id, rsp = self._receive_command()
        field = us_of(rsp, 0x0100)
        if field != 0x8001 or rsp_pc_id != pc_id:
            lib.fail(f"expected a C-STORE-RSP (0x8001) on context {pc_id}, got command 0x{field:04X} on "
                     f"{rsp_pc_id}{self.context()}")
        if us_of(rsp, 0x0120) != message_id:
            lib.fail(f"the C-STORE-RSP answers message {us_of(rsp, 0x0120)}, not {message_id}")
        if us_of(rsp, 0x0800) != 0x0101:
            lib.fail("the C-STORE-RSP announces a data set (Command Data Set Type is not 0x0101)")
        if text_of(rsp, 0x1000) not in ("", sop_instance):
            lib.fail(f"the C-STORE-RSP names instance {text_of(rsp, 0x1000)}, not {sop_instance}")
        return us_of(rsp, 0x0900), text_of(rsp, 0x0902)

    def c_store_odd_fragment(self, context_syntax, sop_class, sop_instance, message_id, data_set):
        """Sends a C-STORE-RQ whose data set starts with an odd-length PDV fragment (fragments are even, PS3.8
        E.2: data elements have even lengths), then the rest; returns the C-STORE-RSP's (Status, Error
        Comment)."""
        pc_id = self.accepted[context_syntax]
        self._send_pdvs(pc_id, True, c_store_rq(sop_class, sop_instance, message_id))
        head, rest = data_set[:101], data_set[101:]
        self._send_pdu(P_DATA_TF, struct.pack(">IBB", len(head) + 2, pc_id, 0x00) + head)
        self._send_pdvs(pc_id, False, rest)
        rsp_pc_id, rsp = self._receive_command()
        if us_of(rsp, 0x0100) != 0x8001 or us_of(rsp, 0x0120) != message_id:
            lib.fail(f"expected the C-STORE-RSP of message {message_id}{self.context()}")
        return us_of(rsp, 0x0900), text_of(rsp, 0x0902)

    # A-RELEASE-RQ / -RP (PS3.8 9.3.6, 9.3.7)
    def release(self):
        self._send_pdu(A_RELEASE_RQ, bytes(4))
        self._read_pdu((A_RELEASE_RP,))
        self.sock.close()


# --- the data sets ----------------------------------------------------------------------------------------

def data_set_of(path):
    """The data set bytes of a Part 10 file (everything after the File Meta Information group) and its SOP
    Instance UID; the file must be Explicit VR Little Endian."""
    ds = lib.read(path, pixels=False)
    if str(ds.file_meta.TransferSyntaxUID) != EXPLICIT_VR_LE:
        lib.fail(f"{path} is not Explicit VR Little Endian")
    with open(path, "rb") as f:
        data = f.read()
    # preamble (128), "DICM" (4), the (0002,0000) element (12), then the group's length
    return data[132 + 12 + int(ds.file_meta.FileMetaInformationGroupLength):], str(ds.SOPInstanceUID)


def parse_data_set(raw):
    from pydicom.filebase import DicomBytesIO
    from pydicom.filereader import read_dataset
    return read_dataset(DicomBytesIO(raw), is_implicit_VR=False, is_little_endian=True)


def same_length_uid(length):
    """A new UID of exactly `length` characters (its last component starts with 1, so no leading zero)."""
    digits = "1" + str(uuid.uuid4().int) + str(uuid.uuid4().int)
    if length - len(UID_ROOT) < 1 or length - len(UID_ROOT) > len(digits):
        lib.fail(f"cannot make a UID of {length} characters")
    return UID_ROOT + digits[:length - len(UID_ROOT)]


def with_instance_uid(raw, old_uid, new_uid):
    """`raw` with the value of its top-level (0008,0018) SOP Instance UID replaced by new_uid (same length)."""
    value = uid_value(old_uid)
    element = b"\x08\x00\x18\x00UI" + struct.pack("<H", len(value)) + value
    at = raw.find(element)
    if at < 0 or len(uid_value(new_uid)) != len(value):
        lib.fail("cannot find the SOP Instance UID element to replace")
    out = raw[:at] + element[:8] + uid_value(new_uid) + raw[at + len(element):]
    if str(parse_data_set(out[:at + len(element)]).SOPInstanceUID) != new_uid:
        lib.fail("replacing the SOP Instance UID did not give a data set with the new UID")
    return out


def pixel_data_value_range(raw):
    """(start, end) of the top-level Pixel Data value in `raw` (explicit VR OB/OW, 4-byte length)."""
    for vr in (b"OB", b"OW"):
        at = raw.rfind(b"\xe0\x7f\x10\x00" + vr + b"\0\0")
        if at >= 0:
            length = struct.unpack_from("<I", raw, at + 8)[0]
            return at + 12, at + 12 + length
    lib.fail("no Pixel Data element in the data set")


def data_set_bytes(ds):
    """A pydicom data set as Explicit VR Little Endian data set bytes (no File Meta Information)."""
    from pydicom.filebase import DicomBytesIO
    from pydicom.filewriter import write_dataset
    out = DicomBytesIO()
    out.is_little_endian, out.is_implicit_VR = True, False
    write_dataset(out, ds)
    return out.getvalue()


def mutated_cases(data, new_uid):
    """(what, SOP class, SOP instance, data set, status, reason, Error Comment start) of each mutation of a
    real file that intake validation refuses."""
    import pydicom
    from pydicom.dataset import Dataset
    from pydicom.sequence import Sequence
    raw_path = os.path.join(data, "dicom", "w2d_raw.dicom")

    def edit(attribute, value):
        def apply(ds):
            if value is None:
                delattr(ds, attribute)
            else:
                setattr(ds, attribute, value)
        return apply

    def sparse_without_positions(ds):
        ds.DimensionOrganizationType = "TILED_SPARSE"
        ds.PerFrameFunctionalGroupsSequence = Sequence([Dataset() for _ in range(int(ds.NumberOfFrames))])

    # (what, edit, status, reason, comment start): the file's 957 x 715 matrix in 256 x 256 tiles is 12 frames.
    mutations = [
        ("Rows 0", edit("Rows", 0), DATA_SET_MISMATCH, "data_set_mismatch", "Rows (0028,0010): 0 is below 1"),
        ("Rows 65535", edit("Rows", 65535), SOP_CLASS_NOT_SUPPORTED, "sop_class_not_supported",
         "Rows (0028,0010): 65535 exceeds"),
        ("Number of Frames 0", edit("NumberOfFrames", 0), DATA_SET_MISMATCH, "data_set_mismatch",
         "Number of Frames (0028,0008): 0 is below 1"),
        ("Number of Frames 2^31-1", edit("NumberOfFrames", 2**31 - 1), DATA_SET_MISMATCH, "data_set_mismatch",
         "Number of Frames (0028,0008): 2147483647, but TILED_FULL"),
        ("Number of Frames off by 5", edit("NumberOfFrames", 17), DATA_SET_MISMATCH, "data_set_mismatch",
         "Number of Frames (0028,0008): 17, but TILED_FULL 4 x 3 tiles hold 12"),
        ("Total Pixel Matrix Columns 0", edit("TotalPixelMatrixColumns", 0), DATA_SET_MISMATCH,
         "data_set_mismatch", "Total Pixel Matrix Columns (0048,0006): 0 is below 1"),
        ("Total Pixel Matrix 10^9", edit("TotalPixelMatrixRows", 10**9), SOP_CLASS_NOT_SUPPORTED,
         "sop_class_not_supported", "Total Pixel Matrix Rows (0048,0007): 1000000000 exceeds"),
        ("Samples per Pixel 0", edit("SamplesPerPixel", 0), DATA_SET_MISMATCH, "data_set_mismatch",
         "Samples per Pixel (0028,0002): 0 is neither 1 nor 3"),
        ("Bits Allocated 7", edit("BitsAllocated", 7), DATA_SET_MISMATCH, "data_set_mismatch",
         "Bits Allocated (0028,0100): 7 is not 1 or a multiple of 8"),
        ("PALETTE COLOR", edit("PhotometricInterpretation", "PALETTE COLOR"), SOP_CLASS_NOT_SUPPORTED,
         "sop_class_not_supported", "Photometric Interpretation (0028,0004): PALETTE COLOR"),
        ("no Pixel Data", edit("PixelData", None), DATA_SET_MISMATCH, "data_set_mismatch",
         "Pixel Data (7FE0,0010): absent"),
        ("TILED_SPARSE without plane positions", sparse_without_positions, DATA_SET_MISMATCH, "data_set_mismatch",
         "Plane Position (Slide) Sequence (0048,021A): no position for frame 1"),
        ("Series Instance UID '1.2 3'", edit("SeriesInstanceUID", "1.2 3"), DATA_SET_MISMATCH, "data_set_mismatch",
         "Series Instance UID (0020,000E): not a valid UID: character 0x20"),
        ("Series Instance UID '1.2\\n3'", edit("SeriesInstanceUID", "1.2\n3"), DATA_SET_MISMATCH,
         "data_set_mismatch", "Series Instance UID (0020,000E): not a valid UID: character 0x0A"),
        ("Study Instance UID '1.02.3'", edit("StudyInstanceUID", "1.02.3"), DATA_SET_MISMATCH, "data_set_mismatch",
         "Study Instance UID (0020,000D): not a valid UID: component '02'"),
    ]
    cases = []
    import warnings
    for what, apply, status, reason, comment in mutations:
        ds = pydicom.dcmread(raw_path)
        uid = new_uid()
        ds.SOPInstanceUID = uid
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pydicom warns about the invalid values it is asked to write
            apply(ds)
            cases.append((what, lib.WSI_SOP_CLASS, uid, data_set_bytes(ds), status, reason, comment))
    # An encapsulated (JPEG) data set on the Explicit VR Little Endian context: a transfer syntax mismatch.
    ds = pydicom.dcmread(os.path.join(data, "dicom", "w2d_jpeg.dicom"))
    uid = new_uid()
    ds.SOPInstanceUID = uid
    cases.append(("encapsulated data set on Explicit VR Little Endian", lib.WSI_SOP_CLASS, uid, data_set_bytes(ds),
                  CANNOT_UNDERSTAND, "cannot_understand",
                  "Pixel Data (7FE0,0010): encapsulated on transfer syntax 1.2.840.10008.1.2.1"))
    return cases


# --- what the daemon says: log lines and metrics ----------------------------------------------------------

def logfmt_fields(line):
    """{key: value} of one logfmt line; quoted values use JSON escapes (service/common/log.cpp)."""
    out = {}
    for m in re.finditer(r'(\w+)=("(?:[^"\\]|\\.)*"|\S*)', line):
        out[m.group(1)] = json.loads(m.group(2)) if m.group(2).startswith('"') else m.group(2)
    return out


def events(daemon, name):
    return [f for f in map(logfmt_fields, list(daemon.lines)) if f.get("event") == name]


def refused_counts(daemon):
    """{reason label: count} of scalestain_instances_refused_total."""
    out = {}
    for key, value in daemon.metrics().items():
        m = re.fullmatch(r'scalestain_instances_refused_total\{reason="([^"]*)"\}', key)
        if m:
            out[m.group(1)] = value
        elif key.startswith("scalestain_instances_refused_total"):
            lib.fail(f"unexpected sample {key}: the metric's only label is reason")
    return out


def all_files(folder):
    return sorted(os.path.join(d, f) for d, _, files in os.walk(folder) for f in files)


# --- the test ---------------------------------------------------------------------------------------------

def body(args, procs):
    lib.require_tools("echoscu")  # lib.Daemon waits for the daemon with a C-ECHO
    work = lib.fresh_dir(args.work)
    storage = lib.fresh_dir(os.path.join(work, "storage"))
    source = os.path.join(args.data, "dicom", "w2d_raw.dicom")
    raw, original_uid = data_set_of(source)
    if str(parse_data_set(raw).SOPInstanceUID) != original_uid:
        lib.fail("the data set offset of w2d_raw.dicom is wrong: its bytes do not parse to the file's data set")

    def new_uid():
        return same_length_uid(len(original_uid))

    # The cases, in order: (what, command SOP class, command SOP instance, data set, status, reason label).
    # Each refused case names a fresh SOP Instance UID in its command, so none can be mistaken for case 5.
    truncated_uid = new_uid()
    truncated = with_instance_uid(raw, original_uid, truncated_uid)
    pixels_start, pixels_end = pixel_data_value_range(truncated)
    truncated = truncated[:len(truncated) // 2 & ~1]  # even: an odd PDV fragment breaks the DIMSE stream
    if not pixels_start < len(truncated) < pixels_end:
        lib.fail("half of the data set does not end inside Pixel Data")
    garbage = random.Random(GARBAGE_SEED).randbytes(GARBAGE_BYTES)
    mismatch_data_uid, mismatch_command_uid = new_uid(), new_uid()
    wrong_class_uid = new_uid()
    cases = [
        ("1 truncated in Pixel Data", lib.WSI_SOP_CLASS, truncated_uid, truncated,
         CANNOT_UNDERSTAND, "cannot_understand"),
        ("2 random bytes", lib.WSI_SOP_CLASS, new_uid(), garbage, CANNOT_UNDERSTAND, "cannot_understand"),
        ("3 SOP Instance UID differs from the command's", lib.WSI_SOP_CLASS, mismatch_command_uid,
         with_instance_uid(raw, original_uid, mismatch_data_uid), DATA_SET_MISMATCH, "data_set_mismatch"),
        ("4 SOP class differs from the context's", CT_IMAGE_STORAGE, wrong_class_uid,
         with_instance_uid(raw, original_uid, wrong_class_uid), SOP_CLASS_NOT_SUPPORTED, "sop_class_not_supported"),
        ("5 intact", lib.WSI_SOP_CLASS, original_uid, raw, SUCCESS, None),
    ]
    cases[4:4] = mutated_cases(args.data, new_uid)
    refused_uids = [c[2] for c in cases if c[4] != SUCCESS] + [mismatch_data_uid]

    daemon = lib.Daemon(args, procs, storage, settings=[NO_JOBS])
    log_tail = lambda: "; daemon log:\n" + daemon.log(20)  # noqa: E731
    counts = refused_counts(daemon)
    client = UpperLayerClient(daemon.dicom_port, CALLING_AE, daemon.ae_title, [lib.WSI_SOP_CLASS, VERIFICATION],
                              context=log_tail)
    if lib.WSI_SOP_CLASS not in client.accepted:
        lib.fail(f"the VL WSI presentation context was not accepted (accepted: {client.accepted})" + log_tail())

    association = None
    comment_starts = {c[0]: c[6] for c in cases if len(c) > 6}
    for message_id, (what, sop_class, sop_instance, data_set, expected, reason, *_) in enumerate(cases, start=1):
        status, comment = client.c_store(lib.WSI_SOP_CLASS, sop_class, sop_instance, message_id, data_set)
        if status != expected:
            lib.fail(f"case {what}: status 0x{status:04X} ({comment!r}), expected 0x{expected:04X}" + log_tail())
        leftovers = all_files(os.path.join(storage, "tmp"))
        if leftovers:
            lib.fail(f"case {what}: files left in storage tmp/ after the response: {leftovers}")
        now = refused_counts(daemon)
        if expected == SUCCESS:
            if now != counts:
                lib.fail(f"case {what}: a success changed scalestain_instances_refused_total: {counts} -> {now}")
            if [e for e in events(daemon, "instance_refused") if e.get("sop") == sop_instance]:
                lib.fail(f"case {what}: the stored instance {sop_instance} was also logged as refused")
            print(f"case {what}: 0x{status:04X}")
            continue
        if not comment:
            lib.fail(f"case {what}: the refusal carries no Error Comment (0000,0902)")
        # The comment keeps 64 characters: the reason must come first, not an instance UID.
        start = comment_starts.get(what, COMMENT_START[reason])
        if not comment.startswith(start[:64]):
            lib.fail(f"case {what}: Error Comment {comment!r} does not start with {start!r}")
        line = lib.wait_until(lambda: [e for e in events(daemon, "instance_refused") if e.get("sop") == sop_instance],
                              10, f"event=instance_refused sop={sop_instance}", log=daemon)
        if len(line) != 1:
            lib.fail(f"case {what}: {len(line)} instance_refused lines for {sop_instance}")
        line = line[0]
        if (line.get("status") != f"0x{expected:04X}" or line.get("reason") != reason or not line.get("message")
                or line.get("sop_class") != sop_class or line.get("calling_ae") != CALLING_AE):
            lib.fail(f"case {what}: the instance_refused line is {line}; expected status 0x{expected:04X}, "
                     f"reason {reason}, sop_class {sop_class}, calling_ae {CALLING_AE} and a message")
        association = association or line.get("association")
        if line.get("association") != association:
            lib.fail(f"case {what}: refused on association {line.get('association')}, the earlier on {association}")
        wanted = dict(counts, **{reason: counts.get(reason, 0) + 1})
        if now != wanted:
            lib.fail(f"case {what}: scalestain_instances_refused_total went {counts} -> {now}, expected {wanted}")
        counts = now
        print(f"case {what}: 0x{status:04X} {comment!r}; logged reason={reason}")

    # The same association served all five and ends with a clean release.
    client.release()
    started = [e for e in events(daemon, "association_started") if e.get("calling_ae") == CALLING_AE]
    if len(started) != 1 or started[0].get("association") != association:
        lib.fail(f"expected one association from {CALLING_AE} (the refusals' {association}), log has {started}")
    ended = lib.wait_until(
        lambda: [e for e in events(daemon, "association_ended") if e.get("association") == association],
        10, f"event=association_ended association={association}", log=daemon)
    if ended[0].get("how") != "released":
        lib.fail(f"the association ended {ended[0].get('how')!r}, expected 'released'")
    lib.wait_until(lambda: daemon.metrics().get("scalestain_associations_active", -1) == 0, 10,
                   "scalestain_associations_active to return to 0", log=daemon)
    # 6. On a second association: an odd-length PDV fragment. The data set is read to its end and refused
    # with 0xC000; the association goes on and stores the intact data set (already stored: a duplicate).
    broken_uid = new_uid()
    refused_uids.append(broken_uid)
    second = UpperLayerClient(daemon.dicom_port, CALLING_AE, daemon.ae_title, [lib.WSI_SOP_CLASS], context=log_tail)
    status, comment = second.c_store_odd_fragment(lib.WSI_SOP_CLASS, lib.WSI_SOP_CLASS, broken_uid, 1,
                                                  with_instance_uid(raw, original_uid, broken_uid))
    if status != CANNOT_UNDERSTAND or not comment.startswith("data set cannot be parsed: PDV fragment of odd"):
        lib.fail(f"case odd fragment: status 0x{status:04X} ({comment!r}), expected 0xC000 naming the odd fragment"
                 + log_tail())
    lib.wait_until(lambda: [e for e in events(daemon, "instance_refused") if e.get("sop") == broken_uid],
                   10, f"event=instance_refused sop={broken_uid}", log=daemon)
    # 7. On the same association: C-STOREs whose command's Affected SOP Instance UID is empty or over 64
    # characters (DCMTK cannot parse the command): 0xC000 naming the attribute, the association goes on.
    for message_id, (what, command_uid) in enumerate([("empty", ""), ("over-long", "1." + "2" * 64)], start=2):
        uid_status, uid_comment = second.c_store(lib.WSI_SOP_CLASS, lib.WSI_SOP_CLASS, command_uid, message_id, raw)
        if uid_status != CANNOT_UNDERSTAND or not uid_comment.startswith("Affected SOP Instance UID (0000,1000): "):
            lib.fail(f"case {what} Affected SOP Instance UID: status 0x{uid_status:04X} ({uid_comment!r}), "
                     "expected 0xC000 naming the attribute" + log_tail())
        print(f"case {what} Affected SOP Instance UID: 0x{uid_status:04X} {uid_comment!r}")
    next_status, next_comment = second.c_store(lib.WSI_SOP_CLASS, lib.WSI_SOP_CLASS, original_uid, 4, raw)
    if next_status != SUCCESS:
        lib.fail(f"case odd fragment: the next instance on the association got 0x{next_status:04X} "
                 f"({next_comment!r})" + log_tail())
    second.release()
    print(f"case odd fragment: 0x{status:04X} {comment!r}; the association went on (0x0000 next)")
    lib.wait_until(lambda: daemon.metrics().get("scalestain_associations_active", -1) == 0, 10,
                   "scalestain_associations_active to return to 0", log=daemon)
    expected_counts = {}
    for case in cases:
        if case[4] != SUCCESS:
            expected_counts[case[5]] = expected_counts.get(case[5], 0) + 1
    expected_counts["cannot_understand"] += 3  # the odd fragment, the empty and the over-long command UID
    if refused_counts(daemon) != expected_counts:
        lib.fail(f"scalestain_instances_refused_total is {refused_counts(daemon)}, expected {expected_counts}")

    # Storage: exactly the intact instance, indexed, its data set as sent; nothing of the refused ones.
    with daemon.index() as db:
        rows = {r["sop_instance_uid"]: dict(r) for r in db.execute("SELECT * FROM instances")}
        conflicts = [dict(r) for r in db.execute("SELECT * FROM conflicts")]
    if set(rows) != {original_uid}:
        lib.fail(f"the index holds instances {sorted(rows)}, expected only {original_uid}")
    if conflicts:
        lib.fail(f"the index holds conflicts {conflicts}")
    row = rows[original_uid]
    stored = os.path.join(storage, row["path"])
    if (row["sop_class_uid"], row["transfer_syntax_uid"], row["calling_ae"]) != (lib.WSI_SOP_CLASS, EXPLICIT_VR_LE,
                                                                                 CALLING_AE):
        lib.fail(f"the index row of {original_uid} is {row}")
    if (not os.path.isfile(stored) or os.path.getsize(stored) != row["size_bytes"]
            or lib.sha256_file(stored) != row["sha256"]):
        lib.fail(f"the stored file {row['path']} does not match its index row")
    if lib.dataset_digest(stored) != lib.dataset_digest(source):
        lib.fail(f"the stored {row['path']} does not hold the data set of {os.path.basename(source)} as sent")
    instance_files = all_files(os.path.join(storage, "instances"))
    if instance_files != [stored]:
        lib.fail(f"storage instances/ holds {instance_files}, expected only {stored}")
    for folder in ("conflicts", "tmp"):
        if all_files(os.path.join(storage, folder)):
            lib.fail(f"storage {folder}/ is not empty: {all_files(os.path.join(storage, folder))}")
    strays = [p for p in all_files(storage) if any(uid in p for uid in refused_uids)]
    if strays:
        lib.fail(f"files named after refused instances: {strays}")
    print(f"stored: only {row['path']}; refusals counted {expected_counts}; association released")

    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
