"""emit stage of travkan-codegen (see docs/architecture.md)."""
