//! Body contacts between robots and with the scene's obstacles, read from MuJoCo's contact list
//! (the contacts of the state at the end of the last tick).
//!
//! - [`World::contact_pairs`] fills a [`ContactPairs`]: which robot–robot and robot–obstacle
//!   pairs touch now. Cheap (one pass over the contact list, a table lookup per geom) and
//!   allocation-free.
//! - [`CollisionCounter`] counts collisions: a pair that touches now and did not touch at the
//!   previous update is one collision (a long touch counts once).
//!
//! Robots collide with each other only in a scene with `robot_collisions = true`: robot `i`'s
//! collision geoms then get contact type bit `2 + i mod 30` and an affinity for every other
//! robot's bit, so robots touch each other but not themselves (robots `i` and `i + 30` share a
//! bit and pass through each other). Without it, robot–robot pairs never touch in MuJoCo.
//! Obstacles collide with every robot (contact bits as the floor).

use crate::harness::World;

/// Bits of the contact type used for robots (`2..32`).
pub(crate) const ROBOT_BITS: usize = 30;

/// The contact type bit of robot `i` in a scene with robot collisions.
pub(crate) fn robot_bit(i: usize) -> i32 {
    1 << (2 + i % ROBOT_BITS)
}

/// The affinity bits of every robot but `i`.
pub(crate) fn other_robot_bits(i: usize, robots: usize) -> i32 {
    (0..robots.min(ROBOT_BITS)).filter(|&j| j != i % ROBOT_BITS).fold(0, |m, j| m | robot_bit(j))
}

/// Which robot–robot and robot–obstacle pairs touch (see [`World::contact_pairs`]). Entities:
/// robots `0..robots`, then obstacles `robots..robots + obstacles`.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPairs {
    robots: usize,
    obstacles: usize,
    touching: Vec<bool>,
}

impl ContactPairs {
    /// No pair touching, for `robots` robots and `obstacles` obstacles.
    pub fn new(robots: usize, obstacles: usize) -> Self {
        let n = robots + obstacles;
        Self { robots, obstacles, touching: vec![false; n * n] }
    }

    /// Number of robots.
    pub fn robots(&self) -> usize {
        self.robots
    }

    /// Number of obstacles.
    pub fn obstacles(&self) -> usize {
        self.obstacles
    }

    fn n(&self) -> usize {
        self.robots + self.obstacles
    }

    fn clear(&mut self) {
        self.touching.fill(false);
    }

    fn mark(&mut self, a: usize, b: usize) {
        let n = self.n();
        if a < n && b < n && a != b {
            let (a, b) = (a.min(b), a.max(b));
            self.touching[a * n + b] = true;
        }
    }

    /// Robots `a` and `b` touch.
    pub fn robots_touch(&self, a: usize, b: usize) -> bool {
        a < self.robots && b < self.robots && self.pair(a, b)
    }

    /// Robot `r` touches obstacle `k`.
    pub fn robot_touches_obstacle(&self, r: usize, k: usize) -> bool {
        r < self.robots && k < self.obstacles && self.pair(r, self.robots + k)
    }

    fn pair(&self, a: usize, b: usize) -> bool {
        let n = self.n();
        let (a, b) = (a.min(b), a.max(b));
        a != b && self.touching[a * n + b]
    }
}

impl World {
    /// Which robot–robot and robot–obstacle pairs touch in the present state (MuJoCo's contact
    /// list; see the module docs). `out` must be sized for this world
    /// ([`ContactPairs::new`] with [`World::robot_count`] and [`World::obstacle_count`]);
    /// otherwise it is resized (allocating). Allocation-free when sized.
    pub fn contact_pairs(&self, out: &mut ContactPairs) {
        let (robots, obstacles) = (self.robot_count(), self.obstacle_count());
        if out.robots != robots || out.obstacles != obstacles {
            *out = ContactPairs::new(robots, obstacles);
        }
        out.clear();
        let entity = self.geom_entities();
        for c in self.data().contact().iter() {
            if c.exclude != 0 {
                continue;
            }
            let e = |g: i32| if g >= 0 { entity.get(g as usize).copied().unwrap_or(-1) } else { -1 };
            let (a, b) = (e(c.geom1), e(c.geom2));
            if a < 0 || b < 0 || a == b {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            // Only pairs with a robot in them (obstacles never touch each other).
            if a < robots || b < robots {
                out.mark(a, b);
            }
        }
    }
}

/// Counts collisions over a run: a pair that touches at an update and did not at the previous
/// one (see the module docs). Allocation-free after [`CollisionCounter::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionCounter {
    now: ContactPairs,
    before: ContactPairs,
    /// Robot–robot collisions so far.
    pub robot_robot: u64,
    /// Robot–obstacle collisions so far.
    pub robot_obstacle: u64,
    /// The first collision: simulated time (s) and the two entities (robot indices; an obstacle
    /// `k` as `robots + k`).
    pub first: Option<(f64, usize, usize)>,
}

impl CollisionCounter {
    /// A counter for `world`'s robots and obstacles.
    pub fn new(world: &World) -> Self {
        let p = ContactPairs::new(world.robot_count(), world.obstacle_count());
        Self { now: p.clone(), before: p, robot_robot: 0, robot_obstacle: 0, first: None }
    }

    /// Reads `world`'s contacts and counts the pairs that started touching.
    pub fn update(&mut self, world: &World) {
        std::mem::swap(&mut self.now, &mut self.before);
        world.contact_pairs(&mut self.now);
        let n = self.now.n();
        let robots = self.now.robots;
        for a in 0..robots.min(n) {
            for b in a + 1..n {
                let i = a * n + b;
                if self.now.touching[i] && !self.before.touching.get(i).copied().unwrap_or(false) {
                    if b < robots {
                        self.robot_robot += 1;
                    } else {
                        self.robot_obstacle += 1;
                    }
                    if self.first.is_none() {
                        self.first = Some((world.time(), a, b));
                    }
                }
            }
        }
    }

    /// All collisions so far (robot–robot + robot–obstacle).
    pub fn total(&self) -> u64 {
        self.robot_robot + self.robot_obstacle
    }

    /// The pairs touching at the last update.
    pub fn touching(&self) -> &ContactPairs {
        &self.now
    }
}
