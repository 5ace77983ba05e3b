"""Ground control station: POI registry, clustering, assignment, photo inbox and score ledger."""
