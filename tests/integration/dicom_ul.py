"""The association part of the DICOM Upper Layer protocol (PS3.8 section 9.3), written from the standard so
that tests can propose exactly the presentation contexts and roles they want and read the answer field by
field, which DCMTK's tools do not allow."""
import socket
import struct

# PDU types (PS3.8 9.3.1)
A_ASSOCIATE_RQ, A_ASSOCIATE_AC, A_ASSOCIATE_RJ, P_DATA_TF, A_RELEASE_RQ, A_RELEASE_RP, A_ABORT = range(1, 8)

APPLICATION_CONTEXT = "1.2.840.10008.3.1.1.1"  # DICOM Application Context Name (PS3.7 A.2.1)
TEST_IMPLEMENTATION_CLASS_UID = "1.2.826.0.1.3680043.8.498.1.57.1"  # the test clients (under pydicom's root)

# Presentation context results of an A-ASSOCIATE-AC (PS3.8 9.3.3.2)
ACCEPTANCE, USER_REJECTION, NO_REASON, ABSTRACT_SYNTAX_NOT_SUPPORTED, TRANSFER_SYNTAXES_NOT_SUPPORTED = range(5)


def ul_item(item_type, payload):
    """An item: type, reserved, 2-byte big-endian length, value."""
    return struct.pack(">BBH", item_type, 0, len(payload)) + payload


def ul_items(data):
    """The (type, value) items packed one after another in data."""
    items, offset = [], 0
    while offset + 4 <= len(data):
        item_type, _, length = struct.unpack_from(">BBH", data, offset)
        items.append((item_type, data[offset + 4:offset + 4 + length]))
        offset += 4 + length
    return items


def _text(value):
    return value.decode("ascii").rstrip("\0 ")


def associate_rq(called_ae, calling_ae, contexts, max_pdu, roles=()):
    """The body of an A-ASSOCIATE-RQ. contexts: {odd context ID: (abstract syntax, [transfer syntaxes])};
    roles: (abstract syntax, scu_role, scp_role) for SCP/SCU Role Selection sub-items (PS3.7 D.3.3.4)."""
    items = b"".join(
        ul_item(0x20, bytes([pc_id, 0, 0, 0]) + ul_item(0x30, abstract.encode("ascii"))
                + b"".join(ul_item(0x40, ts.encode("ascii")) for ts in syntaxes))
        for pc_id, (abstract, syntaxes) in contexts.items())
    user = (ul_item(0x51, struct.pack(">I", max_pdu)) + ul_item(0x52, TEST_IMPLEMENTATION_CLASS_UID.encode("ascii"))
            + b"".join(ul_item(0x54, struct.pack(">H", len(uid)) + uid.encode("ascii") + bytes([scu, scp]))
                       for uid, scu, scp in roles))
    return (struct.pack(">HH", 0x0001, 0) + called_ae.encode("ascii").ljust(16) + calling_ae.encode("ascii").ljust(16)
            + bytes(32) + ul_item(0x10, APPLICATION_CONTEXT.encode("ascii")) + items + ul_item(0x50, user))


def parse_associate_ac(body):
    """What an A-ASSOCIATE-AC body says: {"contexts": {ID: (result, transfer syntax or None)},
    "max_pdu", "implementation_class_uid", "implementation_version_name", "roles": {uid: (scu, scp)}}."""
    answer = {"contexts": {}, "max_pdu": None, "implementation_class_uid": None,
              "implementation_version_name": None, "roles": {}}
    for item_type, value in ul_items(body[68:]):  # the items follow 68 fixed bytes (9.3.3)
        if item_type == 0x21:
            syntaxes = [_text(v) for t, v in ul_items(value[4:]) if t == 0x40]
            answer["contexts"][value[0]] = (value[2], syntaxes[0] if value[2] == ACCEPTANCE and syntaxes else None)
        elif item_type == 0x50:
            for sub_type, sub in ul_items(value):
                if sub_type == 0x51:
                    answer["max_pdu"] = struct.unpack(">I", sub)[0]
                elif sub_type == 0x52:
                    answer["implementation_class_uid"] = _text(sub)
                elif sub_type == 0x55:
                    answer["implementation_version_name"] = _text(sub)
                elif sub_type == 0x54:
                    length = struct.unpack_from(">H", sub)[0]
                    answer["roles"][_text(sub[2:2 + length])] = (sub[2 + length], sub[3 + length])
    return answer


def parse_associate_rq(body):
    """The presentation contexts an A-ASSOCIATE-RQ body proposes: {ID: (abstract syntax, [transfer syntaxes])},
    and its called and calling AE titles."""
    contexts = {}
    for item_type, value in ul_items(body[68:]):
        if item_type == 0x20:
            sub = ul_items(value[4:])
            abstract = next((_text(v) for t, v in sub if t == 0x30), None)
            contexts[value[0]] = (abstract, [_text(v) for t, v in sub if t == 0x40])
    return {"called_ae": _text(body[4:20]), "calling_ae": _text(body[20:36]), "contexts": contexts}


def recv_pdu(sock):
    """(PDU type, body) of the next PDU; raises ConnectionError when the peer closes first."""
    def exact(n):
        buf = bytearray()
        while len(buf) < n:
            chunk = sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionError(f"the peer closed the connection after {len(buf)} of {n} bytes")
            buf += chunk
        return bytes(buf)
    pdu_type, _, length = struct.unpack(">BBI", exact(6))
    return pdu_type, exact(length)


def send_pdu(sock, pdu_type, body):
    sock.sendall(struct.pack(">BBI", pdu_type, 0, len(body)) + body)


def negotiate(port, called_ae, calling_ae, contexts, roles=(), max_pdu=16384, timeout=30):
    """Proposes an association and releases it when accepted. Returns ("AC", parse_associate_ac(...)) or
    ("RJ", (result, source, reason)) (PS3.8 9.3.4)."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        send_pdu(sock, A_ASSOCIATE_RQ, associate_rq(called_ae, calling_ae, contexts, max_pdu, roles))
        pdu_type, body = recv_pdu(sock)
        if pdu_type == A_ASSOCIATE_RJ:
            return "RJ", (body[1], body[2], body[3])
        if pdu_type != A_ASSOCIATE_AC:
            raise ConnectionError(f"PDU type {pdu_type} in answer to an A-ASSOCIATE-RQ")
        answer = parse_associate_ac(body)
        send_pdu(sock, A_RELEASE_RQ, bytes(4))
        pdu_type, _ = recv_pdu(sock)
        if pdu_type != A_RELEASE_RP:
            raise ConnectionError(f"PDU type {pdu_type} in answer to an A-RELEASE-RQ")
        return "AC", answer
