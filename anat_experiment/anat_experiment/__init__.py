"""ANAT experiment tooling: the runner, the offline loop, metrics, reports, bags, laws."""
