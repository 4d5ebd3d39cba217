"""Reading LCM logs: streamed events, the steps of a run paired, series, metrics and figures,
and the `omnitrack log` tools."""
