"""Reports: scenario metrics, and later plots and HTML."""
