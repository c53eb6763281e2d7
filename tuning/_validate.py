"""The project's validator (``fuzzynav.validate``), under the names tuning's modules use."""

from fuzzynav.validate import Named, VariantRegistry, from_data, short_repr, spec, to_data
from fuzzynav.validate import ValidationError as ConfigError

__all__ = ["ConfigError", "Named", "VariantRegistry", "from_data", "short_repr", "spec",
           "to_data"]
