//! Robot-hand motors over CAN: retargeting, MIT-mode and CANopen CiA 402 protocols, SocketCAN, candump logs and a simulated bus.
#![deny(missing_docs)]
