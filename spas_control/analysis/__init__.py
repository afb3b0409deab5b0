"""Analysis of recorded runs: read a bag into arrays (`bag`), compute the
metrics of the contract (`metrics`, pure numpy), print Table III and the JSON (`report`) and draw
Figs. 9 and 10 (`plots`). Nothing here needs a running graph or rclpy: bags are decoded with
rosbags' own type store, so `spas-analyze` works on any machine with numpy and rosbags.
"""
