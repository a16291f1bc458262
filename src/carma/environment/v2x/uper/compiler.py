"""UPER codec compilation: encode/decode closures for every node of a schema tree.

Part of :mod:`carma.environment.v2x.uper`.  :class:`CompiledSchema` is the entry point:
every type of a parsed schema, compiled lazily on first use.
"""

from __future__ import annotations

from typing import Any, Callable

from carma.environment.v2x.errors import DecodeError, EncodeError
from carma.environment.v2x.uper.bits import (
    BitReader,
    BitWriter,
    _bits_for,
    _read_semi_int,
    _read_unconstrained_int,
    _write_semi_int,
    _write_unconstrained_int,
    read_length,
    read_small,
    write_length,
    write_small,
)
from carma.environment.v2x.uper.checks import (
    _bad_type,
    _bit_value,
    _check_content,
    _hex_bytes,
    _short,
    short_repr,
    unknown_index,
)
from carma.environment.v2x.uper.schema import OpenTables, TypeNode, _Resolver
from carma.environment.v2x.uper.sequence import _SequenceCompiler


class _Compiler(_SequenceCompiler):
    """Attaches encode/decode closures to every node of a tree (memoised per node)."""

    def __init__(self, tables: OpenTables, named: Callable[[str], TypeNode]) -> None:
        self.tables = tables
        self.named = named
        self.done: set[int] = set()

    def compile(self, node: TypeNode) -> TypeNode:
        if id(node) in self.done:
            return node
        self.done.add(id(node))
        getattr(self, "_c_" + node.kind)(node)
        return node

    # -- scalars

    def _c_integer(self, node: TypeNode) -> None:
        lo, hi, ext = node.lo, node.hi, node.ext
        if lo is not None and hi is not None:
            nbits = _bits_for(hi - lo)

            def enc_root(w: BitWriter, v: Any) -> None:
                w.acc = (w.acc << nbits) | (v - lo)
                w.nbits += nbits

            exact = (1 << nbits) - 1 == hi - lo

            def dec_root(r: BitReader) -> int:
                v = r.read(nbits) + lo
                if not exact and v > hi:
                    raise DecodeError(f"{v} is outside {lo}..{hi}", r.offset() - nbits)
                return v

            if not ext:

                def enc(w: BitWriter, v: Any) -> None:
                    if type(v) is not int:
                        _bad_type(v, "an integer")
                    if v < lo or v > hi:
                        raise EncodeError(f"{v} is outside {lo}..{hi}")
                    w.acc = (w.acc << nbits) | (v - lo)
                    w.nbits += nbits

                node.encode, node.decode = enc, dec_root
                return

            def enc_ext(w: BitWriter, v: Any) -> None:
                if type(v) is not int:
                    _bad_type(v, "an integer")
                if lo <= v <= hi:
                    w.write(0, 1)
                    enc_root(w, v)
                else:
                    w.write(1, 1)
                    _write_unconstrained_int(w, v)

            def dec_ext(r: BitReader) -> int:
                if r.read(1):
                    return _read_unconstrained_int(r)
                return dec_root(r)

            node.encode, node.decode = enc_ext, dec_ext
            return
        if lo is not None:

            def enc_semi(w: BitWriter, v: Any) -> None:
                if type(v) is not int:
                    _bad_type(v, "an integer")
                if v < lo:
                    raise EncodeError(f"{v} is below the minimum {lo}")
                if ext:
                    w.write(0, 1)
                _write_semi_int(w, v - lo)

            def dec_semi(r: BitReader) -> int:
                if ext and r.read(1):
                    return _read_unconstrained_int(r)
                return _read_semi_int(r) + lo

            node.encode, node.decode = enc_semi, dec_semi
            return

        def enc_unc(w: BitWriter, v: Any) -> None:
            if type(v) is not int:
                _bad_type(v, "an integer")
            if ext:
                w.write(0, 1)
            _write_unconstrained_int(w, v)

        def dec_unc(r: BitReader) -> int:
            if ext:
                r.read(1)
            return _read_unconstrained_int(r)

        node.encode, node.decode = enc_unc, dec_unc

    def _c_boolean(self, node: TypeNode) -> None:
        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not bool:
                _bad_type(v, "true or false")
            w.acc = (w.acc << 1) | v
            w.nbits += 1

        def dec(r: BitReader) -> bool:
            return r.read(1) == 1

        node.encode, node.decode = enc, dec

    def _c_null(self, node: TypeNode) -> None:
        def enc(w: BitWriter, v: Any) -> None:
            if v is not None:
                _bad_type(v, "null")

        def dec(r: BitReader) -> None:
            return None

        node.encode, node.decode = enc, dec

    def _c_enumerated(self, node: TypeNode) -> None:
        names = node.names
        index = {n: i for i, n in enumerate(names)}
        ext_index = {n: i for i, n in enumerate(node.ext_names)}
        ext_names = node.ext_names
        nbits = _bits_for(len(names) - 1) if names else 0
        count = len(names)
        ext = node.ext

        def enc(w: BitWriter, v: Any) -> None:
            i = index.get(v) if type(v) is str else None
            if i is not None:
                if ext:
                    w.write(0, 1)
                w.acc = (w.acc << nbits) | i
                w.nbits += nbits
                return
            j = ext_index.get(v) if type(v) is str else None
            if j is None and ext:
                j = unknown_index(v)
            if j is None:
                more = ", or '...N' for the N-th unknown extension value" if ext else ""
                raise EncodeError(f"{short_repr(v)} is not one of {', '.join(names + ext_names)}{more}")
            w.write(1, 1)
            write_small(w, j)

        def dec(r: BitReader) -> str:
            if ext and r.read(1):
                j = read_small(r)
                if j >= len(ext_names):
                    return f"...{j}"  # a value added by a newer edition: kept so it re-encodes
                return ext_names[j]
            at = r.offset()
            i = r.read(nbits)
            if i >= count:
                raise DecodeError(f"enumeration index {i} is out of range 0..{count - 1}", at)
            return names[i]

        node.encode, node.decode = enc, dec

    # -- strings

    def _size_codec(self, node: TypeNode, what: str) -> tuple[Callable[[BitWriter, int], None], Callable[[BitReader], int]]:
        """Encoder/decoder of the length of a sized type (string or list)."""
        lo = node.lo if node.lo is not None else 0
        hi = node.hi
        ext = node.ext
        if hi is not None and hi < 65536:
            nbits = _bits_for(hi - lo)

            def enc_len(w: BitWriter, n: int) -> None:
                if lo <= n <= hi:
                    if ext:
                        w.write(0, 1)
                    if nbits:
                        w.acc = (w.acc << nbits) | (n - lo)
                        w.nbits += nbits
                    return
                if not ext:
                    bound = f"{lo}" if lo == hi else f"{lo}..{hi}"
                    raise EncodeError(f"{what} {n} is outside SIZE({bound})")
                w.write(1, 1)
                write_length(w, n)

            exact_len = (1 << nbits) - 1 == hi - lo

            def dec_len(r: BitReader) -> int:
                if ext and r.read(1):
                    return read_length(r)
                if not nbits:
                    return lo
                n = r.read(nbits) + lo
                if not exact_len and n > hi:
                    raise DecodeError(f"{what} {n} is outside SIZE({lo}..{hi})", r.offset() - nbits)
                return n

            return enc_len, dec_len

        def enc_len_u(w: BitWriter, n: int) -> None:
            if n < lo:
                raise EncodeError(f"{what} {n} is below the minimum {lo}")
            if ext:
                w.write(0, 1)
            write_length(w, n)

        def dec_len_u(r: BitReader) -> int:
            if ext:
                r.read(1)
            return read_length(r)

        return enc_len_u, dec_len_u

    def _c_octet_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "length")

        def enc(w: BitWriter, v: Any) -> None:
            data = _hex_bytes(v)
            enc_len(w, len(data))
            w.write_bytes(data)

        def dec(r: BitReader) -> str:
            n = dec_len(r)
            return r.read_bytes(n).hex().upper()

        node.encode, node.decode = enc, dec

    def _c_ia5_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "length")

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not str:
                _bad_type(v, "a string")
            enc_len(w, len(v))
            acc = w.acc
            for ch in v:
                code = ord(ch)
                if code > 127:
                    raise EncodeError(f"character {ch!r} is not IA5 (7-bit ASCII)")
                acc = (acc << 7) | code
            w.acc = acc
            w.nbits += 7 * len(v)

        def dec(r: BitReader) -> str:
            n = dec_len(r)
            if n == 0:
                return ""
            raw = r.read(7 * n)
            return "".join(chr((raw >> (7 * (n - 1 - i))) & 0x7F) for i in range(n))

        node.encode, node.decode = enc, dec

    def _c_bit_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "bit length")
        named = node.named_bits
        fixed = node.lo if (node.lo is not None and node.lo == node.hi) else None
        root_lo = node.lo if node.lo is not None else 0
        root_hi = node.hi
        ext = node.ext

        def enc(w: BitWriter, v: Any) -> None:
            value, length, extended = _bit_value(v, named, fixed, root_lo)
            if extended and ext and (root_hi is None or root_lo <= length <= root_hi):
                w.write(1, 1)
                write_length(w, length)
            else:
                enc_len(w, length)
            w.write(value, length)

        def dec(r: BitReader) -> dict[str, Any]:
            extended = False
            if ext:
                extended = r.read(1) == 1
                length = read_length(r) if extended else (dec_len_root(r))
            else:
                length = dec_len(r)
            value = r.read(length)
            nbytes = (length + 7) // 8
            text = (value << (nbytes * 8 - length)).to_bytes(nbytes, "big").hex().upper() if nbytes else ""
            out: dict[str, Any] = {"value": text, "length": length}
            if extended and root_hi is not None and root_lo <= length <= root_hi:
                out["extended"] = True
            return out

        if ext:
            root_only = TypeNode(kind="bit_string", lo=node.lo, hi=node.hi, ext=False)
            _, dec_len_root = self._size_codec(root_only, "bit length")
        node.encode, node.decode = enc, dec

    # -- constructed

    def _c_sequence_of(self, node: TypeNode) -> None:
        element = self.compile(node.element)  # type: ignore[arg-type]
        enc_len, dec_len = self._size_codec(node, "number of elements")
        enc_el, dec_el = element.encode, element.decode

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not list and type(v) is not tuple:
                _bad_type(v, "a list")
            enc_len(w, len(v))
            for i, item in enumerate(v):
                try:
                    enc_el(w, item)
                except EncodeError as exc:
                    exc.path.insert(0, f"[{i}]")
                    raise

        def dec(r: BitReader) -> list[Any]:
            n = dec_len(r)
            out = []
            for i in range(n):
                try:
                    out.append(dec_el(r))
                except DecodeError as exc:
                    exc.path.insert(0, f"[{i}]")
                    raise
            return out

        node.encode, node.decode = enc, dec

    def _c_choice(self, node: TypeNode) -> None:
        root = [(m.name, self.compile(m.node)) for m in node.members]
        adds = [(m.name, self.compile(m.node)) for m in node.additions]
        index = {name: (i, child) for i, (name, child) in enumerate(root)}
        add_index = {name: (i, child) for i, (name, child) in enumerate(adds)}
        nbits = _bits_for(len(root) - 1) if root else 0
        ext = node.ext
        alternatives = ", ".join(name for name, _ in root + adds)

        head_bits = nbits + 1 if ext else nbits

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not dict or len(v) != 1:
                raise EncodeError(f"a CHOICE needs an object with exactly one of: {alternatives}")
            for name, value in v.items():
                pass
            hit = index.get(name)
            if hit is not None:
                w.acc = (w.acc << head_bits) | hit[0]
                w.nbits += head_bits
                try:
                    hit[1].encode(w, value)
                except EncodeError as exc:
                    exc.path.insert(0, name)
                    raise
                return
            if not ext:
                raise EncodeError(f"{name!r} is not one of: {alternatives}")
            add = add_index.get(name)
            if add is not None:
                j, child = add
                inner = BitWriter()
                try:
                    child.encode(inner, value)
                except EncodeError as exc:
                    exc.path.insert(0, name)
                    raise
                data = inner.to_bytes()
            elif name.startswith("...") and name[3:].isdigit():
                j = int(name[3:])
                data = _hex_bytes(value)
            else:
                raise EncodeError(f"{name!r} is not one of: {alternatives}")
            w.write(1, 1)
            write_small(w, j)
            write_length(w, len(data))
            w.write_bytes(data)

        mask = (1 << nbits) - 1
        count = len(root)

        def dec(r: BitReader) -> dict[str, Any]:
            if ext and r.read(1):
                j = read_small(r)
                length = read_length(r)
                start = r.offset()
                data = r.read_bytes(length)
                if j < len(adds):
                    name, child = adds[j]
                    try:
                        return {name: child.decode(BitReader(data, start))}
                    except DecodeError as exc:
                        exc.path.insert(0, name)
                        raise
                return {f"...{j}": data.hex().upper()}
            pos = r.pos
            end = pos + nbits
            if end > r.total:
                _short(r, pos, nbits)
            r.pos = end
            i = (r.big >> (r.total - end)) & mask
            if i >= count:
                raise DecodeError(f"CHOICE index {i} is out of range 0..{count - 1}", r.base + pos)
            name, child = root[i]
            try:
                return {name: child.decode(r)}
            except DecodeError as exc:
                exc.path.insert(0, name)
                raise

        node.encode, node.decode = enc, dec

    def _c_open(self, node: TypeNode) -> None:
        # Open types are handled by the enclosing SEQUENCE (they need the id member);
        # alone they carry raw octets as hex.
        def enc(w: BitWriter, v: Any) -> None:
            data = _hex_bytes(v)
            write_length(w, len(data))
            w.write_bytes(data)

        def dec(r: BitReader) -> str:
            return r.read_bytes(read_length(r)).hex().upper()

        node.encode, node.decode = enc, dec

    def _table_node(self, table: str, key: Any) -> TypeNode | None:
        type_name = self.tables.get(table, {}).get(key) if type(key) is int else None
        if type_name is None:
            return None
        return self.compile(self.named(type_name))

    def _open_encoder(self, node: TypeNode) -> Callable[[BitWriter, Any, dict[str, Any]], None]:
        table, id_member = node.table, node.id_member
        cache: dict[int, TypeNode | None] = {}

        def enc(w: BitWriter, v: Any, siblings: dict[str, Any]) -> None:
            key = siblings.get(id_member)
            if key not in cache:
                cache[key] = self._table_node(table, key)
            child = cache[key]
            if type(v) is str or isinstance(v, (bytes, bytearray)):
                data = _hex_bytes(v)
                if child is not None:  # raw content of a known type: it must be one
                    _check_content(child, data, id_member, key)
            else:
                if child is None:
                    raise EncodeError(
                        f"no type is known for {id_member} {key!r}; give the content as a hex string"
                    )
                inner = BitWriter()
                child.encode(inner, v)
                data = inner.to_bytes()
            write_length(w, len(data))
            w.write_bytes(data)

        return enc

    def _open_decoder(self, node: TypeNode) -> Callable[[BitReader, dict[str, Any]], Any]:
        table, id_member = node.table, node.id_member
        cache: dict[int, TypeNode | None] = {}

        def dec(r: BitReader, siblings: dict[str, Any]) -> Any:
            length = read_length(r)
            start = r.offset()
            data = r.read_bytes(length)
            key = siblings.get(id_member)
            if key not in cache:
                cache[key] = self._table_node(table, key)
            child = cache[key]
            if child is None:
                return data.hex().upper()
            inner = BitReader(data, start)
            value = child.decode(inner)
            if inner.total - inner.pos >= 8:
                raise DecodeError(
                    f"{(inner.total - inner.pos) // 8} unused octets after the content", start + inner.pos
                )
            return value

        return dec


class CompiledSchema:
    """Every type of a parsed schema, compiled lazily to UPER encoders and decoders."""

    def __init__(self, parsed: dict[str, Any], tables: OpenTables) -> None:
        self._resolver = _Resolver(parsed)
        self._compiler = _Compiler(tables, self._resolver.named)
        self.tables = tables

    def has_type(self, name: str) -> bool:
        """True if the schema defines ``name``."""
        return name in self._resolver.types

    def node(self, name: str) -> TypeNode:
        """The compiled node of a top-level type (raises SchemaError if unknown or unsupported)."""
        return self._compiler.compile(self._resolver.named(name))

    def encode(self, name: str, value: Any) -> bytes:
        """UPER-encode ``value`` as type ``name``."""
        node = self.node(name)
        w = BitWriter()
        node.encode(w, value)  # type: ignore[misc]
        return w.to_bytes()

    def decode(self, name: str, data: bytes) -> Any:
        """Decode ``data`` as type ``name``; trailing whole octets are an error."""
        node = self.node(name)
        r = BitReader(data)
        value = node.decode(r)  # type: ignore[misc]
        if r.total - r.pos >= 8:
            raise DecodeError(f"{(r.total - r.pos) // 8} unused octets after the {name}", r.pos)
        return value
