"""The paper's case study (one AV, one transmitter, one pedestrian): its timing rule, run
loop, summary, recheck and report sections."""
