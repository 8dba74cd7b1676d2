"""The one YAML reading rule of every file a user writes (scenarios, scenes).

PyYAML's safe loader, with two changes a user would otherwise meet silently:

* a key given twice in one mapping is an error naming it and both lines
  (PyYAML and Drake's loader keep the last value without a word);
* ``1.0e9`` and ``1e-3`` are numbers, as in YAML 1.2 and in Drake's own
  loader; YAML 1.1 (PyYAML's) would need ``1.0e+9`` and read them as strings.
"""

from __future__ import annotations

import re

import yaml


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` refusing duplicate keys and reading YAML 1.2 exponents."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice (lines {seen[key] + 1} and "
                    f"{key_node.start_mark.line + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def load_yaml(text: str):
    """``text`` parsed with :class:`StrictLoader` (raises ``yaml.YAMLError``)."""
    return yaml.load(text, Loader=StrictLoader)
