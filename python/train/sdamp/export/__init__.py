"""Policy bundle export (docs/bundle.md): the only writer of bundles, and a validating reader.

``write_bundle(out_dir, spec, actor, obs_normalizer)`` exports ``policy.onnx`` (normalizer inside
the graph) and ``bundle.json``; the spec comes from ``spec_from_env_info(env.bundle_info(), ...)``
(a trained policy) or ``g1_bundle_spec(...)`` (fixtures); ``load_bundle(dir)`` validates a bundle
the way the C++ loader does.
"""

from sdamp.export.bundle import (
    SCHEMA_VERSION,
    TERM_DIMS,
    BundleError,
    BundleSpec,
    ObsTermSpec,
    g1_bundle_spec,
    load_bundle,
    spec_from_env_info,
    terms_from_env_cfg,
    write_bundle,
)

__all__ = [
    "SCHEMA_VERSION",
    "TERM_DIMS",
    "BundleError",
    "BundleSpec",
    "ObsTermSpec",
    "g1_bundle_spec",
    "load_bundle",
    "spec_from_env_info",
    "terms_from_env_cfg",
    "write_bundle",
]
