"""Catalog files: every mistake is reported with its file and line."""

import textwrap

import pytest
from typer.testing import CliRunner

from grm.cli import app
from grm.pipeline.ingest.catalog import CatalogError, load_catalog
from grm.pipeline.ingest.source import SourceSpec
from grm.splits import SplitFractions
from tests.builders import CATALOGS, FIXTURE, requires_fixture


def write(tmp_path, text):
    path = tmp_path / "catalog.yaml"
    path.write_text(textwrap.dedent(text))
    (tmp_path / "data").mkdir(exist_ok=True)
    return path


def test_good_catalog_resolves_paths_relative_to_the_file(tmp_path):
    path = write(
        tmp_path,
        """\
        splits: {val: 0.1, test: 0}
        sources:
          - name: my-robot
            format: lerobot
            root: data
            views: {observation.images.cam: front}
            domain: sim
            weight: 2
            task_keys: [language_instruction]
            task_variants: {pick the cup: [grab the cup]}
        """,
    )
    catalog = load_catalog(path)
    [spec] = catalog.sources
    assert spec.root == (tmp_path / "data").resolve()
    assert (spec.name, spec.domain, spec.weight, spec.task_keys) == ("my-robot", "sim", 2.0, ("language_instruction",))
    assert spec.views == {"observation.images.cam": "front"}
    assert spec.task_variants == {"pick the cup": ["grab the cup"]}
    assert catalog.splits == SplitFractions(val=0.1, test=0.0)


@pytest.mark.parametrize(
    ("body", "line", "message"),
    [
        ("    viewz: {a: front}\n", 5, "unknown key 'viewz' in source (valid: "),
        ("    views: {cam: frontal}\n", 5, "camera 'cam': 'frontal' is not a canonical view"),
        ("    domain: space\n", 5, "domain 'space' is not one of real, sim, human"),
        ("    weight: heavy\n", 5, "weight must be a number, got 'heavy' (a string)"),
        ("    weight: 0\n", 5, "weight must be positive, got 0"),
        ("    weight: .inf\n", 5, "weight must be a finite number, got inf"),
        ("    weight: .nan\n", 5, "weight must be a finite number, got nan"),
        ("    task_keys: lang\n", 5, "task_keys must be a list of strings, got 'lang' (a string)"),
        ("    task_keys:\n      - lang\n      - 3\n", 7, "task_keys must be a list of strings; item 2 is 3 (a number)"),
        ("    task: [1, 2]\n", 5, "task must be a string, got [1, 2] (a list)"),
        ("    task_variants: {pick: [1, 2]}\n", 5, "task_variants must be a list of strings; item 1 is 1 (a number)"),
        ("    ? [x]\n    : 1\n", 5, "keys of source must be strings, got ['x'] (a list)"),
        ("    views: {? [x] : top}\n", 5, "a key of views must be a string, got ['x'] (a list)"),
        ("    views: {cam: {? [x] : 1}}\n", 5, "found unhashable key"),
        ("    name: again\n", 5, "duplicate key 'name' in source"),
    ],
)
def test_mistakes_name_file_and_line(tmp_path, body, line, message):
    path = write(tmp_path, "sources:\n  - name: a\n    format: raw_video\n    root: data\n" + body)
    with pytest.raises(CatalogError) as err:
        load_catalog(path)
    assert str(err.value).startswith(f"{path}:{line}: ")
    assert message in str(err.value) and str(err.value).count(str(path)) == 1


def test_splits_type_errors_and_latin1_files_name_file_and_line_once(tmp_path):
    path = write(tmp_path, "splits: {val: x}\nsources:\n  - name: a\n    format: raw_video\n    root: data\n")
    with pytest.raises(CatalogError) as err:
        load_catalog(path)
    assert str(err.value) == f"{path}:1: splits.val must be a number, got 'x' (a string)"
    path.write_bytes("sources:\n  - name: a\n    format: raw_video\n    task: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(CatalogError) as err:
        load_catalog(path)
    assert str(err.value) == f"{path}:4: not UTF-8 text (byte 0xe9); save the catalog as UTF-8"


def test_infinite_weight_is_refused_on_the_command_line_too(tmp_path):
    with pytest.raises(ValueError, match="weight must be a positive finite number, got inf"):
        SourceSpec(name="a", format="raw_video", root=tmp_path, weight=float("inf"))


def test_printed_errors_keep_their_brackets(tmp_path):
    path = write(tmp_path, "sources:\n  - name: A B\n    format: raw_video\n    root: data\n")
    result = CliRunner().invoke(app, ["ingest", "--catalog", str(path), "-c", str(tmp_path / "corpus")])
    assert result.exit_code == 2
    assert "source name 'A B' must match ^[a-z0-9][a-z0-9_.-]*$" in result.output


def test_missing_root_missing_key_bad_yaml_and_duplicates(tmp_path):
    path = write(tmp_path, "sources:\n  - name: a\n    format: raw_video\n    root: nowhere\n")
    with pytest.raises(CatalogError, match=rf"{path}:4: source 'a': root .*nowhere does not exist"):
        load_catalog(path)
    path = write(tmp_path, "sources:\n  - name: a\n    format: raw_video\n")
    with pytest.raises(CatalogError, match=rf"{path}:2: source is missing required key 'root'"):
        load_catalog(path)
    path = write(tmp_path, "sources:\n  - name: a\n   format: [\n")
    with pytest.raises(CatalogError, match=rf"{path}:3: invalid YAML"):
        load_catalog(path)
    twice = "  - name: a\n    format: raw_video\n    root: data\n"
    path = write(tmp_path, "sources:\n" + twice + twice)
    with pytest.raises(CatalogError, match=rf"{path}:5: source name 'a' already used on line 2"):
        load_catalog(path)
    path = write(tmp_path, "source: []\n")
    with pytest.raises(CatalogError, match=rf"{path}:1: unknown key 'source' in catalog"):
        load_catalog(path)


def test_root_override_replaces_a_missing_root(tmp_path):
    path = write(tmp_path, "sources:\n  - name: a\n    format: raw_video\n    root: nowhere\n")
    [spec] = load_catalog(path, {"a": tmp_path / "data"}).sources
    assert spec.root == (tmp_path / "data").resolve()


@requires_fixture
def test_embedded_default_catalog_points_at_the_fixture():
    [spec] = load_catalog(CATALOGS / "robo-dopamine-example.yaml").sources
    assert spec.root == FIXTURE.resolve() and spec.format == "raw_video"


def test_generated_source_needs_no_existing_root_and_its_mistakes_have_lines(tmp_path):
    body = """\
        sources:
          - name: sim
            format: lerobot
            root: generated/sim
            generate:
              metaworld: {tasks: [reach-v3], episodes_per_task: 2, cameras: [topview], size: 32}
        """
    catalog = load_catalog(write(tmp_path, body))
    assert catalog.generators["sim"].tasks == ("reach-v3",) and catalog.generators["sim"].size == 32
    assert catalog.sources[0].root == (tmp_path / "generated" / "sim").resolve()
    bad_task = write(tmp_path, body.replace("[reach-v3]", "[fly-v3]"))
    with pytest.raises(CatalogError, match=rf"{bad_task}:6: metaworld generator: unknown Metaworld task"):
        load_catalog(bad_task)
    bad_key = write(tmp_path, body.replace("size: 32", "pixels: 32"))
    with pytest.raises(CatalogError, match=rf"{bad_key}:6: unknown key 'pixels' in metaworld generator"):
        load_catalog(bad_key)
    raw = write(tmp_path, body.replace("format: lerobot", "format: raw_video"))
    with pytest.raises(CatalogError, match=rf"{raw}:5: source 'sim': a generated source has format lerobot"):
        load_catalog(raw)
