"""Editing a copied bundle's manifest in tests (the Python and the C runtime's bad-bundle tests)."""

import json


def edit_manifest(bundle, edit):
    """Apply ``edit(manifest_dict)`` to ``bundle/manifest.json`` in place; returns ``bundle``."""
    path = bundle / "manifest.json"
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.write_text(json.dumps(manifest))
    return bundle
