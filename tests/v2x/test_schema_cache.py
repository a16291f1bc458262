"""The bundled schema's parse tree is cached on disk exactly as asn1tools parsed it."""

from __future__ import annotations

from pathlib import Path

import asn1tools

from carma.environment.v2x import bundled_schema_path
from carma.environment.v2x.schema_cache import cache_dir, cached_parse


def _counting_parse(calls: list[str]):
    def parse(path: str):
        calls.append(path)
        return asn1tools.parse_files([path])
    return parse


def test_second_parse_comes_from_the_cache_and_equals_the_parser(tmp_path: Path) -> None:
    calls: list[str] = []
    first = cached_parse(bundled_schema_path(), _counting_parse(calls), tmp_path)
    second = cached_parse(bundled_schema_path(), _counting_parse(calls), tmp_path)
    assert len(calls) == 1
    assert second == first == asn1tools.parse_files([bundled_schema_path()])  # tuples stay tuples
    assert len(list(tmp_path.glob("asn1-parse-*.json"))) == 1


def test_an_edited_schema_gets_its_own_entry(tmp_path: Path) -> None:
    schema = tmp_path / "s.asn"
    schema.write_text("M DEFINITIONS AUTOMATIC TAGS ::= BEGIN A ::= INTEGER (0..7) END\n")
    calls: list[str] = []
    a = cached_parse(str(schema), _counting_parse(calls), tmp_path / "cache")
    schema.write_text("M DEFINITIONS AUTOMATIC TAGS ::= BEGIN A ::= INTEGER (0..15) END\n")
    b = cached_parse(str(schema), _counting_parse(calls), tmp_path / "cache")
    assert len(calls) == 2 and a != b
    assert b["M"]["types"]["A"]["restricted-to"] != a["M"]["types"]["A"]["restricted-to"]


def test_a_corrupt_or_unwritable_cache_falls_back_to_parsing(tmp_path: Path) -> None:
    calls: list[str] = []
    cached_parse(bundled_schema_path(), _counting_parse(calls), tmp_path)
    for entry in tmp_path.glob("asn1-parse-*.json"):
        entry.write_text("{not json")
    tree = cached_parse(bundled_schema_path(), _counting_parse(calls), tmp_path)
    assert len(calls) == 2 and tree == asn1tools.parse_files([bundled_schema_path()])
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cached_parse(bundled_schema_path(), _counting_parse(calls), blocker / "sub") == tree  # mkdir fails
    assert len(calls) == 3


def test_cache_dir_from_the_environment(tmp_path: Path) -> None:
    assert cache_dir({"CARMA_CACHE_DIR": str(tmp_path)}) == tmp_path
    assert cache_dir({"CARMA_CACHE_DIR": ""}) is None
    assert cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "carma"
    assert cache_dir({}) == Path.home() / ".cache" / "carma"
