"""Encode+decode rate of the V2X codec beside plain asn1tools on the same schema.

    PYTHONPATH=src .venv/bin/python bench/bench_v2x.py [--seconds 1.0] [--json]

For each message (BSM core only, BSM with part II, SPAT, MAP, MobilityRequest) one
round is: encode the MessageFrame from its JSON form, then decode it back, including the
second step that decodes open types (frame value, part II values).  asn1tools gets the
same work: its values are prepared once in asn1tools' own Python form, and its round
encodes the inner types and the frame, then decodes the frame and the inner types.
Both codecs must produce the original bytes; the script checks that first.

``--geodesy`` also times the conversions the consumers of V2X messages make, with
``carma.environment.geometry`` beside pymap3d (the same formulas, checked bit-identical
first): a received BSM's latitude/longitude to map ENU (sensor fusion), and a mobility
path's 60 ECEF points to geodetic (the mobility router, per point and vectorised).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any, Callable

import asn1tools

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from carma.environment.geometry import GeoPoint, LocalFrame, ecef_to_geodetic  # noqa: E402
from carma.environment.v2x import J2735Codec, bundled_schema_path  # noqa: E402
from carma.environment.v2x.uper import TypeNode  # noqa: E402

VECTORS = next(
    (p for p in (ROOT.parent / "shared" / "interop" / "j2735_vectors.json", Path("/work/shared/interop/j2735_vectors.json")) if p.is_file()),
    Path("/work/shared/interop/j2735_vectors.json"),
)

BSM_CORE_HEX = "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0"


def _bsm_with_part_ii(codec: J2735Codec) -> bytes:
    frame = codec.decode(bytes.fromhex(BSM_CORE_HEX))
    crumbs = [
        {"latOffset": -90 * i, "lonOffset": 35 * i, "elevationOffset": -i, "timeOffset": 100 * i, "speed": 500}
        for i in range(1, 11)
    ]
    frame["value"]["partII"] = [
        {
            "partII-Id": 0,
            "partII-Value": {
                "events": {"value": "0800", "length": 13},
                "pathHistory": {"crumbData": crumbs},
                "pathPrediction": {"radiusOfCurve": 32767, "confidence": 200},
                "lights": {"value": "8000", "length": 9},
            },
        },
        {
            "partII-Id": 2,
            "partII-Value": {
                "classification": 10,
                "vehicleData": {"height": 30, "mass": 40},
                "weatherProbe": {"airTemp": 60, "airPressure": 200},
            },
        },
    ]
    return codec.encode(frame)


def load_samples(codec: J2735Codec) -> dict[str, bytes]:
    samples = {"BSM core": bytes.fromhex(BSM_CORE_HEX), "BSM + part II": _bsm_with_part_ii(codec)}
    if VECTORS.is_file():
        by_type = {v["type"]: bytes.fromhex(v["hex"]) for v in json.loads(VECTORS.read_text())}
        for name in ("SPAT", "MAP", "MobilityRequest"):
            if name in by_type:
                samples[name] = by_type[name]
    if "MAP" in samples:
        # Real MAPs send LaneAttributes-Vehicle as an extension with 0 bits, which
        # asn1tools cannot encode; the comparison uses the same MAP with 8 root bits.
        frame = codec.decode(samples.pop("MAP"))
        for intersection in frame["value"].get("intersections", []):
            for lane in intersection["laneSet"]:
                lane_type = lane["laneAttributes"]["laneType"]
                if "vehicle" in lane_type:
                    lane_type["vehicle"] = {"value": "00", "length": 8}
        samples["MAP"] = codec.encode(frame)
    return samples


# ------------------------------------------------------------------ asn1tools form


def to_asn1tools(node: TypeNode, value: Any) -> Any:
    """The JSON form -> asn1tools' Python form, guided by our node tree (open types: bytes)."""
    kind = node.kind
    if kind == "sequence":
        members = {m.name: m.node for m in node.members + node.additions}
        return {k: to_asn1tools(members[k], v) for k, v in value.items()}
    if kind == "sequence_of":
        return [to_asn1tools(node.element, v) for v in value]  # type: ignore[arg-type]
    if kind == "choice":
        (name, content), = value.items()
        members = {m.name: m.node for m in node.members + node.additions}
        return (name, to_asn1tools(members[name], content))
    if kind in ("octet_string", "open"):
        return bytes.fromhex(value)
    if kind == "bit_string":
        return (bytes.fromhex(value["value"]), value["length"])
    return value


class Asn1toolsRound:
    """Encode+decode of one frame with plain asn1tools, open types in a second step."""

    def __init__(self, spec: Any, codec: J2735Codec, data: bytes) -> None:
        self.spec = spec
        frame = codec.decode(data)
        self.message_type = codec.schema.tables["message"][frame["messageId"]]
        node = codec.schema.node(self.message_type)
        value = dict(frame["value"])
        self.part_ii: list[tuple[int, str, Any]] = []
        if "partII" in value:
            for part in value["partII"]:
                type_name = codec.schema.tables["partII"][part["partII-Id"]]
                inner = to_asn1tools(codec.schema.node(type_name), part["partII-Value"])
                self.part_ii.append((part["partII-Id"], type_name, inner))
            value = {k: v for k, v in value.items() if k != "partII"}
        self.value = to_asn1tools(node, value)
        self.message_id = frame["messageId"]
        self.expected = data

    def encode(self) -> bytes:
        value = self.value
        if self.part_ii:
            value = dict(value)
            value["partII"] = [
                {"partII-Id": pid, "partII-Value": self.spec.encode(tn, inner, check_constraints=True)}
                for pid, tn, inner in self.part_ii
            ]
        content = self.spec.encode(self.message_type, value, check_constraints=True)
        return self.spec.encode("MessageFrame", {"messageId": self.message_id, "value": content}, check_constraints=True)

    def decode(self, data: bytes) -> Any:
        frame = self.spec.decode("MessageFrame", data)
        value = self.spec.decode(self.message_type, frame["value"])
        for part in value.get("partII", []):
            type_name = {0: "VehicleSafetyExtensions", 1: "SpecialVehicleExtensions", 2: "SupplementalVehicleExtensions"}[part["partII-Id"]]
            part["partII-Value"] = self.spec.decode(type_name, part["partII-Value"])
        return value

    def round(self) -> None:
        self.decode(self.encode())


def rate(fn: Callable[[], None], seconds: float) -> float:
    """Rounds per second of ``fn`` over about ``seconds`` (best of three slices)."""
    fn()
    best = 0.0
    for _ in range(3):
        count = 0
        start = time.perf_counter()
        deadline = start + seconds / 3
        while True:
            fn()
            count += 1
            now = time.perf_counter()
            if now >= deadline:
                break
        best = max(best, count / (now - start))
    return best


def geodesy_rows(seconds: float) -> list[dict[str, Any]]:
    """Conversions per second: ours beside pymap3d, after checking they agree bit for bit."""
    import numpy as np
    import pymap3d

    ell = pymap3d.Ellipsoid.from_name("wgs84")
    origin = GeoPoint(38.9558, -77.1497, 85.0)
    o = (origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    frame = LocalFrame(origin)
    lat, lon, alt = frame.to_geodetic(1234.5, -2345.6, 3.0)
    steps = np.arange(60.0)
    x, y, z = (np.asarray(v) for v in frame.enu_to_ecef(1000.0 + 2.5 * steps, -400.0 + 0.1 * steps, 2.0 + 0 * steps))
    xs, ys, zs = x.tolist(), y.tolist(), z.tolist()
    if tuple(frame.to_enu(lat, lon, alt)) != tuple(pymap3d.geodetic2enu(lat, lon, alt, *o, ell=ell)):
        raise SystemExit("geodesy: LocalFrame.to_enu differs from pymap3d")
    if any(not np.array_equal(a, b) for a, b in zip(ecef_to_geodetic(x, y, z), pymap3d.ecef2geodetic(x, y, z, ell=ell))):
        raise SystemExit("geodesy: ecef_to_geodetic differs from pymap3d")
    cases: list[tuple[str, Callable[[], Any], Callable[[], Any]]] = [
        ("BSM lat/lon->ENU", lambda: frame.to_enu(lat, lon, alt), lambda: pymap3d.geodetic2enu(lat, lon, alt, *o, ell=ell)),
        ("path 60 pts, per point", lambda: [ecef_to_geodetic(a, b, c) for a, b, c in zip(xs, ys, zs)],
         lambda: [pymap3d.ecef2geodetic(a, b, c, ell=ell) for a, b, c in zip(xs, ys, zs)]),
        ("path 60 pts, vectorised", lambda: ecef_to_geodetic(x, y, z), lambda: pymap3d.ecef2geodetic(x, y, z, ell=ell)),
    ]
    rows = []
    for name, ours, theirs in cases:
        ours_rate, theirs_rate = rate(ours, seconds), rate(theirs, seconds)
        rows.append({"conversion": name, "carma_per_s": round(ours_rate), "pymap3d_per_s": round(theirs_rate),
                     "ratio": round(ours_rate / theirs_rate, 1)})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.5, help="measuring time per codec and message")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--geodesy", action="store_true", help="also time the consumers' geodesy conversions")
    args = parser.parse_args(argv)
    codec = J2735Codec()
    spec = asn1tools.compile_files(bundled_schema_path(), "uper")
    rows = []
    for name, data in load_samples(codec).items():
        frame = codec.decode(data)
        if codec.encode(frame) != data:
            raise SystemExit(f"{name}: our round trip does not reproduce the bytes")
        plain = Asn1toolsRound(spec, codec, data)
        if plain.encode() != data:
            raise SystemExit(f"{name}: asn1tools does not reproduce the bytes")

        def ours(frame: Any = frame) -> None:
            codec.decode(codec.encode(frame))

        ours_rate = rate(ours, args.seconds)
        plain_rate = rate(plain.round, args.seconds)
        rows.append({
            "message": name,
            "bytes": len(data),
            "carma_per_s": round(ours_rate),
            "asn1tools_per_s": round(plain_rate),
            "ratio": round(ours_rate / plain_rate, 2),
        })
    geo = geodesy_rows(args.seconds) if args.geodesy else []
    if args.json:
        out: dict[str, Any] = {"python": platform.python_version(), "asn1tools": asn1tools.__version__, "rows": rows}
        if geo:
            out["geodesy"] = geo
        print(json.dumps(out, indent=2))
        return 0
    print(f"Python {platform.python_version()}, asn1tools {asn1tools.__version__}; one round = encode + decode")
    print(f"{'message':<16}{'bytes':>6}{'carma/s':>10}{'asn1tools/s':>13}{'ratio':>7}")
    for row in rows:
        print(f"{row['message']:<16}{row['bytes']:>6}{row['carma_per_s']:>10}{row['asn1tools_per_s']:>13}{row['ratio']:>7}")
    if geo:
        print(f"\n{'conversion':<26}{'carma/s':>10}{'pymap3d/s':>11}{'ratio':>7}")
        for row in geo:
            print(f"{row['conversion']:<26}{row['carma_per_s']:>10}{row['pymap3d_per_s']:>11}{row['ratio']:>7}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
