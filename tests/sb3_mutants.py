"""Damaged variants of real Stable-Baselines3 zips (for tests/test_sb3_teacher.py).

Each maker returns ``(name, bytes, must_refuse)`` triples, deterministic for a
seed. ``must_refuse`` is True where the damage hits what the loader uses, so
that loading must end in a ConfigError; False where it may also load (then into
the intact actor). A zip is local file headers (``PK\\x03\\x04``, 30 bytes, then
name and extra field, then the member's bytes), then the central directory
(``PK\\x01\\x02`` entries of 46 bytes, then name, extra field and comment), then
the end record (``PK\\x05\\x06``: entry counts at +8 and +10, directory size at +12,
directory offset at +16).
"""

from __future__ import annotations

import io
import json
import random
import struct
import warnings
import zipfile
from dataclasses import dataclass

import torch

USED = ("data", "policy.pth")
EOCD = b"PK\x05\x06"


@dataclass
class Entry:
    name: str
    cd: int  #: offset of its central-directory entry
    local: int  #: offset of its local header
    start: int  #: offset of its bytes
    size: int  #: compressed size


def entries(blob: bytes) -> list[Entry]:
    end = blob.rfind(EOCD)
    count, _, offset = struct.unpack_from("<HII", blob, end + 10)
    out, pos = [], offset
    for _ in range(count):
        csize, _, nlen, elen, clen = struct.unpack_from("<IIHHH", blob, pos + 20)
        (local,) = struct.unpack_from("<I", blob, pos + 42)
        name = blob[pos + 46:pos + 46 + nlen].decode()
        lnlen, lelen = struct.unpack_from("<HH", blob, local + 26)
        out.append(Entry(name, pos, local, local + 30 + lnlen + lelen, csize))
        pos += 46 + nlen + elen + clen
    return out


def _patch(blob: bytes, at: int, fmt: str, *values) -> bytes:
    b = bytearray(blob)
    struct.pack_into(fmt, b, at, *values)
    return bytes(b)


def _flip(blob: bytes, rng: random.Random, lo: int, hi: int, flips: int) -> bytes:
    b = bytearray(blob)
    for _ in range(flips):
        pos = rng.randrange(lo, hi)
        b[pos] ^= 1 << rng.randrange(8)
    return bytes(b)


def rezip(blob: bytes, replace: dict | None = None, add: list | None = None,
          compression: int = zipfile.ZIP_STORED) -> bytes:
    """The archive rewritten: members in ``replace`` get new bytes (None drops them); ``add`` appends
    ``(ZipInfo or name, bytes)`` pairs."""
    replace = replace or {}
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(blob)) as src, zipfile.ZipFile(out, "w", compression) as dst:
        for info in src.infolist():
            content = replace.get(info.filename, src.read(info))
            if content is not None:
                dst.writestr(info.filename, content)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "Duplicate name": wanted here
            for where, content in add or []:
                dst.writestr(where, content)
    return out.getvalue()


def truncations(blob: bytes, rng: random.Random, n: int):
    fixed = {0, 1, 4, 22, 30, len(blob) - 1, len(blob) - 22, len(blob) - 23}
    for e in entries(blob):
        fixed |= {e.local, e.start, e.start + e.size // 2, e.start + e.size, e.cd}
    cuts = sorted(fixed | {rng.randrange(len(blob)) for _ in range(n)})
    return [(f"cut@{c}", blob[:c], True) for c in cuts if 0 <= c < len(blob)]


def bit_flips(blob: bytes, rng: random.Random, n: int):
    """Anywhere in the file: in an unused member or a name they may leave the used members whole."""
    return [(f"flip{i}", _flip(blob, rng, 0, len(blob), rng.randint(1, 4)), False) for i in range(n)]


def member_flips(blob: bytes, rng: random.Random, n: int, compression: int = zipfile.ZIP_STORED):
    """Bits flipped inside the bytes of ``data`` or ``policy.pth`` (stored, or deflated first)."""
    tag = "stored" if compression == zipfile.ZIP_STORED else "deflated"
    if compression != zipfile.ZIP_STORED:
        blob = rezip(blob, compression=compression)
    out = []
    for e in entries(blob):
        if e.name in USED:
            for i in range(n):
                out.append((f"{tag}-{e.name}-flip{i}", _flip(blob, rng, e.start, e.start + e.size,
                                                             rng.randint(1, 3)), True))
    return out


def directory_damage(blob: bytes):
    """Wrong CRCs, sizes, offsets, names, methods and flags in the headers; a broken end record."""
    end = blob.rfind(EOCD)
    out = [
        ("eocd-offset+1", _patch(blob, end + 16, "<I", struct.unpack_from("<I", blob, end + 16)[0] + 1), True),
        ("eocd-offset-0", _patch(blob, end + 16, "<I", 0), True),
        ("eocd-offset-huge", _patch(blob, end + 16, "<I", 2**32 - 1), True),
        ("eocd-size-huge", _patch(blob, end + 12, "<I", 2**32 - 1), True),
        # zipfile reads the directory by its size, not by the entry counts: these may load
        ("eocd-count-0", _patch(blob, end + 8, "<HH", 0, 0), False),
        ("eocd-count-65535", _patch(blob, end + 8, "<HH", 65535, 65535), False),
        ("eocd-signature", _patch(blob, end, "<I", 0), True),
    ]
    for e in entries(blob):
        used = e.name in USED
        (crc,) = struct.unpack_from("<I", blob, e.cd + 16)
        out += [
            (f"{e.name}-cd-crc", _patch(blob, e.cd + 16, "<I", crc ^ 0x5A5A5A5A), used),
            (f"{e.name}-both-crcs", _patch(_patch(blob, e.cd + 16, "<I", crc ^ 1), e.local + 14, "<I", crc ^ 1), used),
            (f"{e.name}-cd-signature", _patch(blob, e.cd, "<I", 0), True),
            (f"{e.name}-local-signature", _patch(blob, e.local, "<I", 0), used),
            # a stored member is read by its uncompressed size: a wrong compressed size may load
            (f"{e.name}-csize-huge", _patch(blob, e.cd + 20, "<I", 2**32 - 2), False),
            (f"{e.name}-size-huge", _patch(blob, e.cd + 24, "<I", 2**31), used),
            (f"{e.name}-csize-0", _patch(blob, e.cd + 20, "<I", 0), False),
            # a name or extra field that swallows the entries after it: those of unused members may go
            (f"{e.name}-name-len-huge", _patch(blob, e.cd + 28, "<H", 65535), used),
            (f"{e.name}-extra-len-huge", _patch(blob, e.cd + 30, "<H", 65535), used),
            (f"{e.name}-local-offset-0", _patch(blob, e.cd + 42, "<I", 0), used and e.local != 0),
            (f"{e.name}-local-offset+3", _patch(blob, e.cd + 42, "<I", e.local + 3), used),
            (f"{e.name}-local-offset-huge", _patch(blob, e.cd + 42, "<I", 2**32 - 1), used),
            (f"{e.name}-method-99", _patch(blob, e.cd + 10, "<H", 99), used),
            (f"{e.name}-method-deflate", _patch(_patch(blob, e.cd + 10, "<H", 8), e.local + 8, "<H", 8), used),
            (f"{e.name}-method-lzma", _patch(_patch(blob, e.cd + 10, "<H", 14), e.local + 8, "<H", 14), used),
            (f"{e.name}-encrypted", _patch(_patch(blob, e.cd + 8, "<H", 1), e.local + 6, "<H", 1), used),
        ]
    return out


def member_types(blob: bytes):
    """Used members missing, doubled, or of another type (a directory, a symlink)."""
    out = []
    for name in USED:
        content = zipfile.ZipFile(io.BytesIO(blob)).read(name)
        as_dir = zipfile.ZipInfo(name + "/")
        as_dir.external_attr = (0o40755 << 16) | 0x10
        dir_attr = zipfile.ZipInfo(name)
        dir_attr.external_attr = (0o40755 << 16) | 0x10
        link = zipfile.ZipInfo(name)
        link.external_attr = 0o120777 << 16
        fifo = zipfile.ZipInfo(name)
        fifo.external_attr = 0o10644 << 16
        out += [
            (f"{name}-missing", rezip(blob, {name: None}), True),
            (f"{name}-a-directory", rezip(blob, {name: None}, [(as_dir, b"")]), True),
            (f"{name}-with-directory-attributes", rezip(blob, {name: None}, [(dir_attr, content)]), True),
            (f"{name}-a-symlink", rezip(blob, {name: None}, [(link, b"/etc/passwd")]), True),
            (f"{name}-a-fifo", rezip(blob, {name: None}, [(fifo, content)]), True),
            (f"{name}-twice", rezip(blob, add=[(name, content)]), True),
            (f"{name}-empty", rezip(blob, {name: b""}), True),
        ]
    out.append(("nested-zip-as-policy", rezip(blob, {"policy.pth": blob}), True))
    return out


def data_variants(blob: bytes, rng: random.Random):
    """``data`` replaced by garbage, by JSON that is not an object, or by an object that lies."""
    zf = zipfile.ZipFile(io.BytesIO(blob))
    data = json.loads(zf.read("data"))
    raw = [
        ("garbage", rng.randbytes(4000)),
        ("not-utf8", b"\xff\xfe" + zf.read("data")[2:]),
        ("cut-json", zf.read("data")[: len(zf.read("data")) // 2]),
        ("list", b"[1, 2, 3]"),
        ("number", b"3"),
        ("null", b"null"),
        ("string", b'"policy"'),
        ("deep", b"[" * 200_000 + b"]" * 200_000),
        ("empty-object", b"{}"),
    ]
    out = [(f"data-{tag}", rezip(blob, {"data": content}), True) for tag, content in raw]

    def lie(tag, change):
        d = json.loads(json.dumps(data))
        change(d)
        out.append((f"data-{tag}", rezip(blob, {"data": json.dumps(d).encode()}), True))

    lie("no-policy-class", lambda d: d.pop("policy_class"))
    lie("policy-class-string", lambda d: d.__setitem__("policy_class", "SACPolicy"))
    lie("policy-module-other", lambda d: d["policy_class"].__setitem__("__module__", "evil.policies"))
    lie("policy-cnn", lambda d: d["policy_class"].__setitem__("__init__", "<function CnnPolicy.__init__ at 0x1>"))
    lie("no-action-space", lambda d: d.pop("action_space"))
    lie("action-space-list", lambda d: d.__setitem__("action_space", [1, 2]))
    lie("action-discrete", lambda d: d["action_space"].__setitem__(":type:",
                                                                    "<class 'gymnasium.spaces.discrete.Discrete'>"))
    lie("action-multibinary", lambda d: d["action_space"].__setitem__(
        ":type:", "<class 'gymnasium.spaces.multi_binary.MultiBinary'>"))
    lie("action-shape-none", lambda d: d["action_space"].__setitem__("_shape", None))
    lie("action-shape-wrong", lambda d: d["action_space"].__setitem__("_shape", [7]))
    lie("action-low-other", lambda d: d["action_space"].__setitem__("low", "[" + "-0.5 " * d["action_space"]["_shape"][0] + "]"))
    lie("obs-dict", lambda d: d["observation_space"].__setitem__(":type:", "<class 'gymnasium.spaces.dict.Dict'>"))
    lie("obs-shape-wrong", lambda d: d["observation_space"].__setitem__("_shape", [99]))
    lie("use-sde-text", lambda d: d.__setitem__("use_sde", "yes"))
    lie("kwargs-list", lambda d: d.__setitem__("policy_kwargs", [1]))
    lie("net-arch-wrong", lambda d: d.setdefault("policy_kwargs", {}).__setitem__("net_arch", [5, 5, 5]))
    lie("activation-os-system", lambda d: d.setdefault("policy_kwargs", {}).__setitem__(
        "activation_fn", "<class 'os.system'>"))
    lie("activation-lookalike", lambda d: d.setdefault("policy_kwargs", {}).__setitem__(
        "activation_fn", "<class 'mymodule.ReLU'>"))
    lie("extractor-cnn", lambda d: d.setdefault("policy_kwargs", {}).__setitem__(
        "features_extractor_class", "<class 'stable_baselines3.common.torch_layers.NatureCNN'>"))
    if data["policy_class"]["__module__"].endswith("sac.policies"):
        lie("clip-mean-negative", lambda d: (d.__setitem__("use_sde", True),
                                             d["policy_kwargs"].__setitem__("clip_mean", -1.0)))
        lie("clip-mean-text", lambda d: (d.__setitem__("use_sde", True),
                                         d["policy_kwargs"].__setitem__("clip_mean", "2")))
        lie("sde-flipped", lambda d: (d.__setitem__("use_sde", not d.get("use_sde")),
                                      d["policy_kwargs"].__setitem__("clip_mean", 2.0)))
    if data["policy_class"]["__module__"].endswith("common.policies"):
        lie("squash-text", lambda d: d.setdefault("policy_kwargs", {}).__setitem__("squash_output", "true"))
    return out


def state_variants(blob: bytes):
    """``policy.pth`` replaced by state dicts of the wrong shapes, types or contents."""
    zf = zipfile.ZipFile(io.BytesIO(blob))
    state = torch.load(io.BytesIO(zf.read("policy.pth")), weights_only=True)
    actor_keys = [k for k in state if k.endswith(".weight") and (k.startswith("actor.mu") or
                  k.startswith("actor.latent_pi") or k.startswith("mlp_extractor.policy_net") or
                  k.startswith("action_net"))]
    key = actor_keys[0]
    bias = key[: -len("weight")] + "bias"

    def saved(obj) -> bytes:
        buf = io.BytesIO()
        torch.save(obj, buf)
        return buf.getvalue()

    def changed(**kw):
        s = dict(state)
        for k, v in kw.items():
            if v is None:
                s.pop(k.replace("__", "."), None)
            else:
                s[k.replace("__", ".")] = v
        return s

    w = state[key]
    variants = {
        "transposed": {key: w.t().contiguous()},
        "extra-row": {key: torch.cat([w, w[:1]])},
        "weight-1d": {key: w.reshape(-1)},
        "no-bias-shape": {bias: torch.zeros(w.shape[0] + 1)},
        "no-weight": {key: None},
        "int64": {key: w.to(torch.int64)},
        "bool": {key: w > 0},
        "complex": {key: w.to(torch.complex64)},
        "nan": {key: torch.full_like(w, float("nan"))},
        "inf": {key: torch.full_like(w, float("inf"))},
        "sparse": {key: w.to_sparse()},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # quantized tensors are deprecated: still loadable
        variants["quantized"] = {key: torch.quantize_per_tensor(w.float(), 0.1, 0, torch.qint8)}
    out = [(f"state-{tag}", rezip(blob, {"policy.pth": saved(changed(**kw))}), True)
           for tag, kw in variants.items()]
    others = {
        "list": list(state.values()),
        "number": 3.0,
        "int-keys": {i: v for i, v in enumerate(state.values())},
        "nested": {**state, "actor": {"mu": w}},
        "value-number": {**state, "extra": 1.0},
        "empty": {},
    }
    out += [(f"state-{tag}", rezip(blob, {"policy.pth": saved(obj)}), True) for tag, obj in others.items()]
    inner = zf.read("policy.pth")
    out += [
        ("state-garbage", rezip(blob, {"policy.pth": random.Random(0).randbytes(3000)}), True),
        ("state-cut", rezip(blob, {"policy.pth": inner[: len(inner) // 2]}), True),
    ]
    return out


def all_mutants(blob: bytes, seed: int, per_kind: int = 30):
    rng = random.Random(seed)
    return [
        *truncations(blob, rng, per_kind),
        *bit_flips(blob, rng, per_kind),
        *member_flips(blob, rng, per_kind // 6),
        *member_flips(blob, rng, per_kind // 3, zipfile.ZIP_DEFLATED),
        *directory_damage(blob),
        *member_types(blob),
        *data_variants(blob, rng),
        *state_variants(blob),
    ]
