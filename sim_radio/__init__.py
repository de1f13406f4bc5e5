"""A discrete-event 2.4 GHz channel with nRF24L01+ radios: datasheet timing, loss models and faults,
behind the same radio interface a real driver offers, so schedulers and firmware run on it unchanged.
"""
