"""SEQUENCE code generation for the UPER compiler.

Part of :mod:`carma.environment.v2x.uper`: a SEQUENCE's encoder and decoder are generated
as Python source from the schema tree (small scalar members inline, the rest through
their own closures) and compiled once, which is several times faster than walking the
tree per value.
"""

from __future__ import annotations

from typing import Any, Callable

from carma.environment.v2x.errors import DecodeError, EncodeError
from carma.environment.v2x.uper.bits import (
    BitReader,
    BitWriter,
    _bits_for,
    read_length,
    read_small,
    write_length,
    write_small,
)
from carma.environment.v2x.uper.checks import (
    _bad_type,
    _enum_dec,
    _enum_enc,
    _extra_additions,
    _last_present,
    _range_dec,
    _range_enc,
    _short,
    _unknown_field,
)
from carma.environment.v2x.uper.schema import TypeNode


class _SequenceCompiler:
    """The SEQUENCE part of :class:`~carma.environment.v2x.uper.compiler._Compiler` (a mixin)."""

    # provided by _Compiler, which this mixin is combined with (declared for type checkers)
    compile: Callable[[TypeNode], TypeNode]
    _open_encoder: Callable[[TypeNode], Callable[[BitWriter, Any, dict[str, Any]], None]]
    _open_decoder: Callable[[TypeNode], Callable[[BitReader, dict[str, Any]], Any]]

    def _c_sequence(self, node: TypeNode) -> None:
        # Compile children first; a recursive reference is reached through a thunk so
        # that its closures exist by the time it is called.
        members = [(m.name, self.compile(m.node), m.optional) for m in node.members]
        additions = [(m.name, self.compile(m.node)) for m in node.additions]
        names = frozenset(m.name for m in node.members) | frozenset(m.name for m in node.additions)
        add_names = [name for name, _ in additions]
        ext = node.ext
        optional_names = [name for name, _, opt in members if opt]
        n_opt = len(optional_names)
        env: dict[str, Any] = {
            "DecodeError": DecodeError,
            "EncodeError": EncodeError,
            "_bad_type": _bad_type,
            "_short": _short,
            "_range_dec": _range_dec,
            "_range_enc": _range_enc,
            "_enum_enc": _enum_enc,
            "_enum_dec": _enum_dec,
            "_unknown_field": _unknown_field,
            "_extra_additions": _extra_additions,
            "NAMES": names,
            "N_ADD": len(node.additions),
        }

        n_add = len(additions)

        def enc_additions(w: BitWriter, v: dict[str, Any], extra: dict[int, bytes] | None) -> None:
            count = _last_present(add_names, v) + 1
            if extra:
                count = max(count, max(extra) + 1)
            write_small(w, count - 1)
            for i in range(count):
                w.write(1 if (i < n_add and add_names[i] in v) or (extra and i in extra) else 0, 1)
            for i in range(count):
                if i < n_add and add_names[i] in v:
                    name, child = additions[i]
                    inner = BitWriter()
                    try:
                        child.encode(inner, v[name])  # type: ignore[misc]
                    except EncodeError as exc:
                        exc.path.insert(0, name)
                        raise
                    data = inner.to_bytes()
                elif extra and i in extra:
                    data = extra[i]  # an addition this schema does not know, as received
                else:
                    continue
                write_length(w, len(data))
                w.write_bytes(data)

        def dec_additions(r: BitReader, out: dict[str, Any]) -> None:
            count = read_small(r) + 1
            present = r.read(count)
            for i in range(count):
                if not (present >> (count - 1 - i)) & 1:
                    continue
                length = read_length(r)
                start = r.offset()
                data = r.read_bytes(length)
                if i < n_add:
                    name, child = additions[i]
                    try:
                        out[name] = child.decode(BitReader(data, start))  # type: ignore[misc]
                    except DecodeError as exc:
                        exc.path.insert(0, name)
                        raise
                else:  # added by a newer edition: keep its octets so re-encoding preserves it
                    out[f"...{i}"] = data.hex().upper()

        env["_enc_additions"] = enc_additions
        env["_dec_additions"] = dec_additions
        env["ADD_NAMES"] = tuple(add_names)

        enc_lines = [
            "def enc(w, v):",
            "    if type(v) is not dict:",
            "        _bad_type(v, 'an object')",
            "    xa = None",
            "    if not NAMES.issuperset(v):",
            "        xa = _extra_additions(v, NAMES, N_ADD)" if ext else "        _unknown_field(v, NAMES)",
            "    m = None",
            "    try:",
            "        acc = w.acc",
            "        nb = w.nbits",
        ]
        dec_lines = [
            "def dec(r):",
            "    big = r.big",
            "    total = r.total",
            "    pos = r.pos",
            "    m = None",
            "    out = {}",
            "    try:",
        ]
        if ext:
            if add_names:
                enc_lines.append("        pa = bool(xa) or any(k in v for k in ADD_NAMES)")
            else:
                enc_lines.append("        pa = bool(xa)")
            enc_lines += ["        acc = (acc << 1) | pa", "        nb += 1"]
            dec_lines += [
                "        e = pos + 1",
                "        if e > total: _short(r, pos, 1)",
                "        xb = (big >> (total - e)) & 1",
                "        pos = e",
            ]
        if n_opt:
            terms = " | ".join(f"(({name!r} in v) << {n_opt - 1 - k})" for k, name in enumerate(optional_names))
            enc_lines += [f"        acc = (acc << {n_opt}) | {terms}", f"        nb += {n_opt}"]
            dec_lines += [
                f"        e = pos + {n_opt}",
                f"        if e > total: _short(r, pos, {n_opt})",
                f"        bm = (big >> (total - e)) & {(1 << n_opt) - 1}",
                "        pos = e",
            ]
        opt_k = 0
        for i, (name, child, opt) in enumerate(members):
            key = repr(name)
            ind = "        "
            if opt:
                bit = 1 << (n_opt - 1 - opt_k)
                opt_k += 1
                enc_lines += [f"{ind}if {key} in v:", f"{ind}    m = {key}", f"{ind}    x = v[{key}]"]
                dec_lines += [f"{ind}if bm & {bit}:", f"{ind}    m = {key}"]
                ind += "    "
            else:
                enc_lines += [
                    f"{ind}m = {key}",
                    f"{ind}if {key} not in v: raise EncodeError('missing mandatory field')",
                    f"{ind}x = v[{key}]",
                ]
                dec_lines += [f"{ind}m = {key}"]
            self._emit_member(i, child, env, enc_lines, dec_lines, ind, key)
        enc_lines += ["        w.acc = acc", "        w.nbits = nb"]
        if ext:
            enc_lines += ["        if pa:", "            m = None", "            _enc_additions(w, v, xa)"]
        enc_lines += [
            "    except EncodeError as exc:",
            "        if m is not None: exc.path.insert(0, m)",
            "        raise",
        ]
        dec_lines.append("        r.pos = pos")
        if ext:
            dec_lines += ["        if xb:", "            m = None", "            _dec_additions(r, out)"]
        dec_lines += [
            "    except DecodeError as exc:",
            "        if m is not None: exc.path.insert(0, m)",
            "        raise",
            "    return out",
        ]
        exec(compile("\n".join(enc_lines) + "\n" + "\n".join(dec_lines) + "\n", f"<uper {node.name or 'SEQUENCE'}>", "exec"), env)  # noqa: S102 - generated from the schema tree, no external input
        node.encode, node.decode = env["enc"], env["dec"]

    def _emit_member(
        self, i: int, child: TypeNode, env: dict[str, Any], enc: list[str], dec: list[str], ind: str, key: str
    ) -> None:
        """Append the encode/decode statements of one member (inline for small scalars)."""
        kind = child.kind
        if kind == "integer" and not child.ext and child.lo is not None and child.hi is not None:
            lo, hi = child.lo, child.hi
            n = _bits_for(hi - lo)
            enc += [
                f"{ind}if type(x) is not int: _bad_type(x, 'an integer')",
                f"{ind}if x < {lo} or x > {hi}: _range_enc(x, {lo}, {hi})",
            ]
            if n:
                enc += [f"{ind}acc = (acc << {n}) | (x - {lo})", f"{ind}nb += {n}"]
                dec += [
                    f"{ind}e = pos + {n}",
                    f"{ind}if e > total: _short(r, pos, {n})",
                    f"{ind}x = ((big >> (total - e)) & {(1 << n) - 1}) + {lo}",
                ]
                if (1 << n) - 1 != hi - lo:
                    dec.append(f"{ind}if x > {hi}: _range_dec(r, pos, x, {lo}, {hi})")
                dec += [f"{ind}pos = e", f"{ind}out[{key}] = x"]
            else:
                dec.append(f"{ind}out[{key}] = {lo}")
            return
        if kind == "boolean":
            enc += [
                f"{ind}if type(x) is not bool: _bad_type(x, 'true or false')",
                f"{ind}acc = (acc << 1) | x",
                f"{ind}nb += 1",
            ]
            dec += [
                f"{ind}e = pos + 1",
                f"{ind}if e > total: _short(r, pos, 1)",
                f"{ind}out[{key}] = ((big >> (total - e)) & 1) == 1",
                f"{ind}pos = e",
            ]
            return
        if kind == "enumerated" and not child.ext and child.names:
            n = _bits_for(len(child.names) - 1)
            env[f"IDX{i}"] = {name: k for k, name in enumerate(child.names)}
            env[f"ENUM{i}"] = tuple(child.names)
            enc += [
                f"{ind}k = IDX{i}.get(x) if type(x) is str else None",
                f"{ind}if k is None: _enum_enc(x, ENUM{i})",
                f"{ind}acc = (acc << {n}) | k",
                f"{ind}nb += {n}",
            ]
            dec += [
                f"{ind}e = pos + {n}",
                f"{ind}if e > total: _short(r, pos, {n})",
                f"{ind}k = (big >> (total - e)) & {(1 << n) - 1}",
            ]
            if (1 << n) != len(child.names):
                dec.append(f"{ind}if k >= {len(child.names)}: _enum_dec(r, pos, k, {len(child.names)})")
            dec += [f"{ind}pos = e", f"{ind}out[{key}] = ENUM{i}[k]"]
            return
        env[f"E{i}"] = (lambda c: lambda w, x: c.encode(w, x))(child) if child.encode is None else child.encode
        env[f"D{i}"] = (lambda c: lambda r: c.decode(r))(child) if child.decode is None else child.decode
        if kind == "open":
            env[f"E{i}"] = self._open_encoder(child)
            env[f"D{i}"] = self._open_decoder(child)
            enc += [f"{ind}w.acc = acc", f"{ind}w.nbits = nb", f"{ind}E{i}(w, x, v)", f"{ind}acc = w.acc", f"{ind}nb = w.nbits"]
            dec += [f"{ind}r.pos = pos", f"{ind}out[{key}] = D{i}(r, out)", f"{ind}pos = r.pos"]
            return
        enc += [f"{ind}w.acc = acc", f"{ind}w.nbits = nb", f"{ind}E{i}(w, x)", f"{ind}acc = w.acc", f"{ind}nb = w.nbits"]
        dec += [f"{ind}r.pos = pos", f"{ind}out[{key}] = D{i}(r)", f"{ind}pos = r.pos"]
