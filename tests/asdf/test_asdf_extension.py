"""The extension, its manifest and schemas: registration, coverage, metaschema validity."""

from __future__ import annotations

import inspect
from importlib.metadata import entry_points

import asdf
import asdf.schema
import pytest
import yaml
from astropy.modeling import Model

import wfc3gwcs.models
from wfc3gwcs.asdf import extension as ext
from wfc3gwcs.testing.assertions import leaves
from wfc3gwcs.testing.cases import model_cases, solution_cases, wcs_cases

SCHEMA_NAMES = ("lithographic_table-1.1.0", "table_inverse-1.0.0", "polynomial_inverse-1.0.0",
                "solution-1.1.0")
#: The fast path's tags (a FusedChain, FastWCS and GridWCS wrapping their standard objects).
FAST_PATH_NAMES = ("fused_chain-1.0.0", "fast_wcs-1.0.0", "grid_wcs-1.0.0")
MANIFEST_SCHEMA = "asdf://asdf-format.org/core/schemas/extension_manifest-1.0.0"


def public_model_classes() -> list[type]:
    """Every public astropy Model subclass exported from wfc3gwcs.models (introspection)."""
    found = []
    for name in getattr(wfc3gwcs.models, "__all__", dir(wfc3gwcs.models)):
        obj = getattr(wfc3gwcs.models, name)
        if not name.startswith("_") and inspect.isclass(obj) and issubclass(obj, Model):
            found.append(obj)
    return found


def our_extension():
    matches = [e for e in asdf.get_config().extensions if e.extension_uri == ext.EXTENSION_URI]
    assert len(matches) == 1
    return matches[0]


def test_entry_points_are_registered():
    groups = {g: {e.name: e.value for e in entry_points(group=g)}
              for g in ("asdf.extensions", "asdf.resource_mappings")}
    assert groups["asdf.extensions"]["wfc3gwcs"] == "wfc3gwcs.asdf.extension:get_extensions"
    assert (groups["asdf.resource_mappings"]["wfc3gwcs"]
            == "wfc3gwcs.asdf.extension:get_resource_mappings")
    assert our_extension().package_name == "wfc3gwcs"


def test_public_model_classes_are_discovered():
    classes = public_model_classes()
    names = {c.__name__ for c in classes}
    assert {"LithographicTable", "TableInverse", "PolynomialInverse"} <= names


@pytest.mark.parametrize("cls", public_model_classes(), ids=lambda c: c.__name__)
def test_every_public_model_class_is_handled_and_round_tripped(cls):
    manager = asdf.AsdfFile().extension_manager
    assert manager.handles_type(cls), f"{cls.__name__} has no converter"
    converter = manager.get_converter_for_type(cls)
    assert converter.extension.extension_uri == ext.EXTENSION_URI
    tag = converter.select_tag(None, None) if hasattr(converter, "select_tag") else None
    tags = [t.tag_uri for t in our_extension().tags]
    assert tag in tags and tag.startswith(ext.TAG_URI_PREFIX)
    # ... and the round-trip test has at least one case holding an instance of it.
    objects = [f() for _, f in model_cases() + wcs_cases()]
    models = [o.forward_transform if hasattr(o, "forward_transform") else o for o in objects]
    inverses = []
    for m in models:
        for leaf in leaves(m):
            if getattr(leaf, "_user_inverse", None) is not None:
                inverses.append(leaf._user_inverse)
        for sub in (m.traverse_postorder() if hasattr(m, "traverse_postorder") else []):
            if getattr(sub, "_user_inverse", None) is not None:
                inverses.append(sub._user_inverse)
    held = {type(leaf) for m in models + inverses for leaf in leaves(m)}
    assert cls in held


def test_solution_type_is_handled():
    manager = asdf.AsdfFile().extension_manager
    assert manager.handles_type(wfc3gwcs.Solution)
    assert isinstance(solution_cases()[0][1](), wfc3gwcs.Solution)


def test_standard_pieces_keep_standard_tags(tmp_path):
    """Only the custom nodes carry wfc3gwcs tags; everything else is a standard tag."""
    path = wfc3gwcs.save(wfc3gwcs.bundled_solution("F606W", 2), tmp_path / "s.asdf")
    text = path.read_bytes().split(b"\n...\n")[0].decode()
    ours = sorted({line.split("!<")[1].split(">")[0] for line in text.splitlines()
                   if "!<asdf://wfc3gwcs.org" in line})
    assert ours == sorted(ext.TAG_URI_PREFIX + n for n in SCHEMA_NAMES)
    for standard in ("transform/polynomial-", "transform/affine-", "transform/shift-",
                     "transform/scale-", "transform/remap_axes-", "transform/compose-",
                     "transform/identity-", "transform/add-", "transform/concatenate-"):
        assert f"!transform/{standard.split('/')[1]}" in text, standard


@pytest.mark.parametrize("name", SCHEMA_NAMES + FAST_PATH_NAMES)
def test_schema_is_valid_against_the_metaschema(name):
    uri = ext.SCHEMA_URI_PREFIX + name
    content = asdf.get_config().resource_manager[uri]
    schema = yaml.safe_load(content)
    assert schema["id"] == uri
    assert schema["$schema"] == "http://stsci.edu/schemas/yaml-schema/draft-01"
    asdf.schema.check_schema(schema)  # raises on an invalid schema
    # the file in schemas/ is the one that is served
    assert (ext.schemas_root() / f"{name}.yaml").read_bytes() == content
    # and asdf can load it with every $ref resolved (the transform-1.x base included)
    loaded = asdf.schema.load_schema(uri, resolve_references=True)
    assert "allOf" in loaded


def test_schema_check_rejects_a_broken_schema():
    """The metaschema check above can fail: a schema with a bad keyword value is refused."""
    schema = yaml.safe_load(asdf.get_config().resource_manager[
        ext.SCHEMA_URI_PREFIX + "lithographic_table-1.1.0"])
    schema["definitions"]["cells"]["minItems"] = "one"
    with pytest.raises(asdf.exceptions.ValidationError):
        asdf.schema.check_schema(schema)


def test_manifest_is_valid_and_lists_every_schema():
    content = asdf.get_config().resource_manager[ext.MANIFEST_URI]
    manifest = yaml.safe_load(content)
    asdf.schema.validate(manifest, schema=asdf.schema.load_schema(MANIFEST_SCHEMA))
    assert manifest["id"] == ext.MANIFEST_URI
    assert manifest["extension_uri"] == ext.EXTENSION_URI
    tags = {t["tag_uri"]: t["schema_uri"] for t in manifest["tags"]}
    legacy = ("lithographic_table-1.0.0", "correction_inverse-1.0.0", "solution-1.0.0")
    assert tags == {ext.TAG_URI_PREFIX + n: ext.SCHEMA_URI_PREFIX + n
                    for n in SCHEMA_NAMES + FAST_PATH_NAMES + legacy}  # legacy: to be refused
    bad = dict(manifest, tags=[{"schema_uri": "x"}])  # tag_uri is required
    with pytest.raises(asdf.exceptions.ValidationError):
        asdf.schema.validate(bad, schema=asdf.schema.load_schema(MANIFEST_SCHEMA))


def test_schema_example_validates_and_loads(tmp_path):
    """The example in the lithographic_table schema is valid and reads as a model."""
    uri = ext.SCHEMA_URI_PREFIX + "lithographic_table-1.1.0"
    schema = yaml.safe_load(asdf.get_config().resource_manager[uri])
    example = schema["examples"][0][2]
    body = "model: " + example.strip().replace("\n", "\n  ")
    path = tmp_path / "example.asdf"
    path.write_text("#ASDF 1.0.0\n#ASDF_STANDARD 1.6.0\n%YAML 1.1\n%TAG ! tag:stsci.edu:asdf/\n"
                    "--- !core/asdf-1.1.0\n" + body + "\n...\n")
    model = wfc3gwcs.load(path)
    assert isinstance(model, wfc3gwcs.LithographicTable)
    assert model.grid.shape == (2, 3)
    assert model.table_x[1, 0] == 0.03
    dx, dy = model(50.0, 12.5)  # first x-zone (one cell): linear in y between rows 0, 1
    assert dx == 0.0 + (12.5 - 0.0) / 50.0 * 0.03 and dy == 0.0


def test_distortion_model_is_stored_as_its_composable_chain(tmp_path):
    """Whatever class distortion_model returns (a fused fast-path chain or a plain
    CompoundModel), the file holds the standard compose tree (for a fused chain wrapped in
    the ``fused_chain`` tag, which names the kernel) and loads back as that class."""
    from astropy.modeling import CompoundModel

    model = wfc3gwcs.distortion_model("F555W", 2)
    assert isinstance(model, CompoundModel)
    manager = asdf.AsdfFile().extension_manager
    assert manager.handles_type(type(model))
    path = wfc3gwcs.save(model, tmp_path / "m.asdf")
    with asdf.open(path, _force_raw_types=True) as af:
        node = af.tree["model"]
        if node._tag == ext.TAG_URI_PREFIX + "fused_chain-1.0.0":
            assert node["kind"] == "distortion"
            node = node["chain"]
        assert node._tag.startswith("tag:stsci.edu:asdf/transform/compose-1.")
        assert node["name"] == "wfc3uvis_f555w_chip2"
        assert "inverse" not in node  # derived from the parts' inverses on reading
    loaded = wfc3gwcs.load(path)
    assert type(loaded) is type(model)
    assert type(loaded.inverse) is type(model.inverse)


def test_only_chains_the_fast_path_reproduces_are_refused(tmp_path):
    """A user's compound model keeps its class on loading, even under a chain's name."""
    from astropy.modeling import CompoundModel
    from astropy.modeling.models import Scale, Shift

    for name in ("my_chain", "wfc3uvis_f606w_chip1", "wfc3uvis_f606w_chip1_inverse"):
        model = Shift(1.0) & Scale(2.0)
        model.name = name
        path = wfc3gwcs.save(model, tmp_path / f"{name}.asdf")
        loaded = wfc3gwcs.load(path)
        assert type(loaded) is CompoundModel
        assert loaded(3.0, 4.0) == (4.0, 8.0)


def test_build_wcs_is_stored_as_a_plain_gwcs_wcs(tmp_path):
    """Whatever WCS class build_wcs returns, the file holds gwcs's own wcs tag (readable by
    gwcs alone; for a FastWCS wrapped in the ``fast_wcs`` tag) and loads back as that class;
    a hand-built WCS stays a gwcs.WCS."""
    from gwcs import WCS

    from wfc3gwcs.examples import example_wcs
    from wfc3gwcs.testing.cases import small_wcs

    wcs = example_wcs("F606W", 2)
    assert isinstance(wcs, WCS)
    assert asdf.AsdfFile().extension_manager.handles_type(type(wcs))
    path = wfc3gwcs.save(wcs, tmp_path / "w.asdf")
    with asdf.open(path, _force_raw_types=True) as af:
        node = af.tree["wcs"]
        if node._tag == ext.TAG_URI_PREFIX + "fast_wcs-1.0.0":
            node = node["wcs"]
        assert node._tag.startswith("tag:stsci.edu:gwcs/wcs-")
    loaded = wfc3gwcs.load(path)
    assert type(loaded) is type(wcs)
    assert loaded.pixel_shape == wcs.pixel_shape and loaded.name == wcs.name
    path = wfc3gwcs.save(small_wcs(), tmp_path / "small.asdf")
    assert type(wfc3gwcs.load(path)) is WCS


def test_a_renamed_or_deep_copied_chain_keeps_the_fast_path(tmp_path):
    """The fast path is recognised by the chain's structure and types, not its name."""
    import copy

    from wfc3gwcs.fast import FusedChain

    model = copy.deepcopy(wfc3gwcs.distortion_model("F390W", 2))
    assert isinstance(model, FusedChain)
    model.name = "my own name"
    loaded = wfc3gwcs.load(wfc3gwcs.save(model, tmp_path / "renamed.asdf"))
    assert isinstance(loaded, FusedChain) and loaded.name == "my own name"
    assert loaded(100.0, 200.0) == model(100.0, 200.0)
    assert isinstance(loaded.inverse, FusedChain)
