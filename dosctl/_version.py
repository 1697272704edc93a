"""The version of dosctl (one place; the package namespace and the manifests read it)."""

__version__ = "0.1.0"
