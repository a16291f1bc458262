"""The ``carma v2x`` CLI and the user-supplied ASN.1 fallback."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import pytest

from carma.cli import main
from carma.environment.v2x import ENV_ASN, EncodeError, J2735Codec, SchemaError

from .conftest import load_vectors

BSM_HEX = "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0"
OTHER_ASN = str(Path(__file__).parent / "data" / "other_messages.asn")


def test_decode_prints_one_json_object_per_frame(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["v2x", "decode", BSM_HEX, BSM_HEX]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2
    frame = json.loads(lines[0])
    assert frame["messageId"] == 20 and frame["value"]["coreData"]["id"] == "F03AD610"


def test_decode_then_encode_returns_the_original_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    hexes = [v["hex"].upper() for v in load_vectors()] or [BSM_HEX]
    assert main(["v2x", "decode", *hexes]) == 0
    decoded = capsys.readouterr().out
    path = tmp_path / "frames.jsonl"
    path.write_text(decoded)
    assert main(["v2x", "encode", str(path)]) == 0
    assert capsys.readouterr().out.split() == hexes


def test_decode_reads_hex_lines_from_stdin(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO(f"{BSM_HEX}\n\n# comment\n{BSM_HEX.lower()}\n"))
    assert main(["v2x", "decode", "-"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 2


def test_decode_failure_exits_2_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["v2x", "decode", BSM_HEX[:30]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("error: value") and "(at bit " in err[0]


def test_encode_failure_names_the_field(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    frame = J2735Codec().decode(bytes.fromhex(BSM_HEX))
    frame["value"]["coreData"]["heading"] = 28801
    monkeypatch.setattr("sys.stdin", io.StringIO(json.dumps(frame)))
    assert main(["v2x", "encode", "-"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: value.coreData.heading: 28801 is outside 0..28800"


def test_encode_reports_bad_json_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO('{"messageId": 20}\n{not json\n'))
    assert main(["v2x", "encode", "-"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "error: line 1: value: missing mandatory field"
    assert err[1].startswith("error: line 2: <top>: not JSON")


def test_sae_file_handles_other_message_types() -> None:
    codec = J2735Codec(OTHER_ASN)
    frame: dict[str, Any] = {
        "messageId": 250,
        "value": {"count": 5, "tag": "ABCD", "flags": {"value": "A0", "length": 3}, "mode": {"slow": 4}},
    }
    data = codec.encode(frame)
    assert codec.decode(data) == frame
    assert J2735Codec().decode(data)["value"] == data[3:].hex().upper()  # without the file: hex


def test_sae_file_encode_checks_constraints() -> None:
    codec = J2735Codec(OTHER_ASN)
    frame = {"messageId": 250, "value": {"count": 500, "tag": "ABCD", "flags": {"value": "80", "length": 3}, "mode": {"fast": None}}}
    with pytest.raises(EncodeError) as info:
        codec.encode(frame)
    assert info.value.path[0] == "value"


def test_sae_file_from_environment() -> None:
    codec = J2735Codec.from_environment({ENV_ASN: OTHER_ASN})
    assert codec.decode(codec.encode({"messageId": 250, "value": {"count": 1, "tag": "0000", "flags": {"value": "00", "length": 2}, "mode": {"fast": None}}}))["value"]["count"] == 1


def test_missing_sae_file_is_a_schema_error(tmp_path: Path) -> None:
    with pytest.raises(SchemaError, match="no ASN.1 file"):
        J2735Codec(str(tmp_path / "nope.asn"))


def test_cli_asn_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = J2735Codec(OTHER_ASN).encode({"messageId": 250, "value": {"count": 9, "tag": "0102", "flags": {"value": "40", "length": 2}, "mode": {"fast": None}}})
    assert main(["v2x", "decode", "--asn", OTHER_ASN, data.hex()]) == 0
    assert json.loads(capsys.readouterr().out)["value"]["count"] == 9
