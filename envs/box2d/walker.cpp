// The part of Box2D that Gymnasium's BipedalWalker uses, as plain C functions for the Rust side
// (envs/src/bipedal_walker/box2d.rs). Each function does what one line of Gymnasium's
// bipedal_walker.py asks of pybox2d, with pybox2d's defaults.
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include <Box2D/Box2D.h>

extern "C" void iterdiayn_box2d_assert_failed(const char* condition) {
    std::fprintf(stderr, "Box2D: assertion failed: %s\n", condition);
    std::abort();
}

namespace {

// Gymnasium's ContactDetector: the hull touching anything ends the episode; a lower leg's contact
// is set when one of its contacts begins and cleared when one of them ends.
class Detector : public b2ContactListener {
public:
    b2Body* hull = nullptr;
    b2Body* lower[2] = {nullptr, nullptr};
    bool game_over = false;
    bool contact[2] = {false, false};

    void BeginContact(b2Contact* c) override {
        b2Body* a = c->GetFixtureA()->GetBody();
        b2Body* b = c->GetFixtureB()->GetBody();
        if (a == hull || b == hull) game_over = true;
        for (int k = 0; k < 2; ++k)
            if (a == lower[k] || b == lower[k]) contact[k] = true;
    }

    void EndContact(b2Contact* c) override {
        b2Body* a = c->GetFixtureA()->GetBody();
        b2Body* b = c->GetFixtureB()->GetBody();
        for (int k = 0; k < 2; ++k)
            if (a == lower[k] || b == lower[k]) contact[k] = false;
    }
};

// Gymnasium's LidarCallback: fixtures outside category 1 are passed over; each hit clips the ray,
// so the last fraction reported is the nearest.
class Lidar : public b2RayCastCallback {
public:
    float32 fraction = 1.0f;

    float32 ReportFixture(b2Fixture* fixture, const b2Vec2&, const b2Vec2&, float32 f) override {
        if ((fixture->GetFilterData().categoryBits & 1) == 0) return -1.0f;
        fraction = f;
        return f;
    }
};

}  // namespace

struct BwWorld {
    b2World world;
    Detector detector;
    explicit BwWorld(const b2Vec2& gravity) : world(gravity) {}
};

extern "C" {

BwWorld* bw_new(float gx, float gy) {
    return new BwWorld(b2Vec2(gx, gy));
}

void bw_free(BwWorld* w) {
    // Gymnasium's _destroy takes the listener away before it destroys the bodies.
    w->world.SetContactListener(nullptr);
    delete w;
}

b2Body* bw_body(BwWorld* w, int dynamic, float x, float y, float angle) {
    b2BodyDef def;
    def.type = dynamic ? b2_dynamicBody : b2_staticBody;
    def.position.Set(x, y);
    def.angle = angle;
    return w->world.CreateBody(&def);
}

static void add_fixture(b2Body* body, const b2Shape* shape, float density, float friction, uint16_t category,
                        uint16_t mask) {
    b2FixtureDef def;
    def.shape = shape;
    def.density = density;
    def.friction = friction;
    def.restitution = 0.0f;
    def.filter.categoryBits = category;
    def.filter.maskBits = mask;
    body->CreateFixture(&def);
}

void bw_polygon(b2Body* body, const float* xy, int n, float density, float friction, uint16_t category,
                uint16_t mask) {
    b2Vec2 points[b2_maxPolygonVertices];
    for (int i = 0; i < n; ++i) points[i].Set(xy[2 * i], xy[2 * i + 1]);
    b2PolygonShape shape;
    shape.Set(points, n);
    add_fixture(body, &shape, density, friction, category, mask);
}

void bw_box(b2Body* body, float hx, float hy, float density, float friction, uint16_t category, uint16_t mask) {
    b2PolygonShape shape;
    shape.SetAsBox(hx, hy);
    add_fixture(body, &shape, density, friction, category, mask);
}

void bw_edge(b2Body* body, float x1, float y1, float x2, float y2, float friction, uint16_t category) {
    b2EdgeShape shape;
    shape.m_vertex1.Set(x1, y1);
    shape.m_vertex2.Set(x2, y2);
    add_fixture(body, &shape, 0.0f, friction, category, 0xFFFF);
}

void bw_force_to_center(b2Body* body, float fx, float fy) {
    body->ApplyForceToCenter(b2Vec2(fx, fy), true);
}

// def: local anchor A (x, y), local anchor B (x, y), reference angle, lower and upper limit, the
// motor's largest torque and its speed.
b2RevoluteJoint* bw_revolute(BwWorld* w, b2Body* a, b2Body* b, const float* def) {
    b2RevoluteJointDef d;
    d.bodyA = a;
    d.bodyB = b;
    d.localAnchorA.Set(def[0], def[1]);
    d.localAnchorB.Set(def[2], def[3]);
    d.referenceAngle = def[4];
    d.enableLimit = true;
    d.lowerAngle = def[5];
    d.upperAngle = def[6];
    d.enableMotor = true;
    d.maxMotorTorque = def[7];
    d.motorSpeed = def[8];
    return static_cast<b2RevoluteJoint*>(w->world.CreateJoint(&d));
}

void bw_motor(b2RevoluteJoint* j, float speed, float torque) {
    j->SetMotorSpeed(speed);
    j->SetMaxMotorTorque(torque);
}

// out: the joint's angle and speed.
void bw_joint(const b2RevoluteJoint* j, float* out) {
    out[0] = j->GetJointAngle();
    out[1] = j->GetJointSpeed();
}

// out: x, y, angle, x and y velocity, angular velocity.
void bw_state(const b2Body* b, float* out) {
    out[0] = b->GetPosition().x;
    out[1] = b->GetPosition().y;
    out[2] = b->GetAngle();
    out[3] = b->GetLinearVelocity().x;
    out[4] = b->GetLinearVelocity().y;
    out[5] = b->GetAngularVelocity();
}

void bw_watch(BwWorld* w, b2Body* hull, b2Body* lower1, b2Body* lower2) {
    w->detector.hull = hull;
    w->detector.lower[0] = lower1;
    w->detector.lower[1] = lower2;
    w->world.SetContactListener(&w->detector);
}

// out: game over, lower leg 1 and lower leg 2 on the ground.
void bw_contacts(const BwWorld* w, uint8_t* out) {
    out[0] = w->detector.game_over;
    out[1] = w->detector.contact[0];
    out[2] = w->detector.contact[1];
}

void bw_step(BwWorld* w, float dt, int velocity_iterations, int position_iterations) {
    w->world.Step(dt, velocity_iterations, position_iterations);
}

float bw_ray(const BwWorld* w, float x1, float y1, float x2, float y2) {
    Lidar lidar;
    w->world.RayCast(&lidar, b2Vec2(x1, y1), b2Vec2(x2, y2));
    return lidar.fraction;
}

}  // extern "C"
