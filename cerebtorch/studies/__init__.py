"""Studies: scripted experiments on the model that write their raw numbers and figures."""
