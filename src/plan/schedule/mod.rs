//! When things happen in a plan, whatever engine chose its routes: the earliest schedule
//! under the timing constraints ([`timing`]), the one deadline every stage of a plan asks
//! how much time is left ([`budget`]), and a valid lower bound of J that says how far from
//! optimal a plan may be ([`bound`]).
//!
//! Owns no state beyond a plan: pure functions over routes and tables. May not touch the
//! engines (`exact`, `lns`, `greedy` use it, not the other way) or read the clock anywhere
//! but the budget's one reading.

pub mod bound;
pub mod budget;
pub mod timing;
