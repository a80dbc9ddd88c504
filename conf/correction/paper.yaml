# @package _global_
# The paper's corrections (DESIGN §5, §6): the database's grid of crops, paper eq. 3's 1/d weights, the
# camera position and every measured component into the filter, Q = diag(0.01 x 6). conf/flight.yaml holds these values.
